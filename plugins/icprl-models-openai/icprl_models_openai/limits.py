"""What `icprl serve` refuses before it spends memory or model time on a request, each check cheaper than the next.

Order (`ChatServer` applies them in this order, so a hostile request is refused by the first, cheapest check it
fails): the body's size from its `Content-Length` (413, and again while reading, so a body that lies about its length
is cut off); JSON structure on the raw bytes (how many objects and arrays, how deep); after parsing, the exact depth;
the number of images and the characters of text, counted on the messages before anything is decoded; each image's
pixel size read from its header (PNG, JPEG, GIF, WebP: OpenAI's formats) before it is decoded; the prompt's text
tokens against the context before it is queued; `n` × `max_tokens`. Every refusal names its limit and the option that
sets it, in OpenAI's error shape.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from http import HTTPStatus
from typing import Any

from icprl_core.validation import bracket_depth


@dataclass(frozen=True)
class Limits:
    """The server's per-request limits; the defaults fit the `openai` backend's own requests (8 images of a few
    hundred KB, 32 samples of at most `max_new_tokens`) with room to spare."""

    max_body_bytes: int = 16 * 2**20
    max_json_depth: int = 32
    max_json_containers: int = 10_000
    max_images: int = 16
    max_image_pixels: int = 4096 * 4096
    max_request_pixels: int = 2 * 4096 * 4096  # all images together, decoded as RGB: 100 MB
    max_prompt_chars: int = 200_000
    max_request_tokens: int | None = None  # n × max_tokens; None: 32 × the server's max_new_tokens
    max_request_s: float = 60.0
    max_queue: int = 64
    read_timeout_s: float = 30.0

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if value is not None and value <= 0:
                raise ValueError(f"{name} must be positive, got {value}")


class LimitExceeded(Exception):
    """A request over one of the limits: the message names the limit; `status` is the HTTP answer, with `headers`;
    `unread_bytes` of the body were left unread."""

    def __init__(self, message: str, status: HTTPStatus = HTTPStatus.BAD_REQUEST, *,
                 headers: dict[str, str] | None = None, unread_bytes: int = 0) -> None:
        super().__init__(message)
        self.status, self.headers, self.unread_bytes = status, headers or {}, unread_bytes


def check_raw_json(raw: bytes, limits: Limits) -> None:
    """Refuse a body whose JSON would be too deep or hold too many objects and arrays, from its bytes alone.

    Brackets inside strings are counted too, so both figures are upper bounds (a prompt that quotes a few brackets
    costs nothing: the limits are far above what a chat request holds); the exact depth is checked after parsing."""
    containers = raw.count(b"[") + raw.count(b"{")
    if containers <= limits.max_json_depth:
        return  # cannot be deeper than it has containers
    depth = bracket_depth(raw)
    if depth > limits.max_json_depth:
        raise LimitExceeded(f"JSON nested {depth} deep is over the nesting depth limit of {limits.max_json_depth}")
    if containers > limits.max_json_containers:
        raise LimitExceeded(f"JSON with {containers} objects and arrays is over the limit of "
                            f"{limits.max_json_containers}")


def check_messages(messages: Any, limits: Limits) -> None:
    """Count image parts and text characters of chat messages before any image is decoded or text tokenized."""
    if not isinstance(messages, list):
        return  # the request model reports the wrong type
    images = chars = 0
    for message in messages:
        content = message.get("content") if isinstance(message, dict) else None
        parts = [content] if isinstance(content, str) else content if isinstance(content, list) else []
        for part in parts:
            if isinstance(part, str):
                chars += len(part)
            elif isinstance(part, dict) and part.get("type") == "image_url":
                images += 1
            elif isinstance(part, dict) and isinstance(part.get("text"), str):
                chars += len(part["text"])
    if images > limits.max_images:
        raise LimitExceeded(f"{images} images are over the limit of {limits.max_images} per request (--max-images)")
    if chars > limits.max_prompt_chars:
        raise LimitExceeded(f"a prompt of {chars} characters is over the limit of {limits.max_prompt_chars} "
                            "(--max-prompt-chars)")


def image_size(raw: bytes) -> tuple[str, int, int]:
    """(format, width, height) from an image file's header, without decoding it; ValueError for anything but PNG,
    JPEG, GIF and WebP, or a header too short to say."""
    if raw.startswith(b"\x89PNG\r\n\x1a\n") and raw[12:16] == b"IHDR" and len(raw) >= 24:
        width, height = struct.unpack(">II", raw[16:24])
        return "PNG", width, height
    if raw[:6] in (b"GIF87a", b"GIF89a") and len(raw) >= 10:
        width, height = struct.unpack("<HH", raw[6:10])
        return "GIF", width, height
    if raw[:4] == b"RIFF" and raw[8:12] == b"WEBP" and len(raw) >= 30:
        return ("WEBP", *_webp_size(raw))
    if raw[:2] == b"\xff\xd8":
        return ("JPEG", *_jpeg_size(raw))
    raise ValueError("not a PNG, JPEG, GIF or WebP image")


def _webp_size(raw: bytes) -> tuple[int, int]:
    chunk = raw[12:16]
    if chunk == b"VP8X":
        return 1 + int.from_bytes(raw[24:27], "little"), 1 + int.from_bytes(raw[27:30], "little")
    if chunk == b"VP8L":
        bits = int.from_bytes(raw[21:25], "little")
        return 1 + (bits & 0x3FFF), 1 + ((bits >> 14) & 0x3FFF)
    if chunk == b"VP8 ":
        width, height = struct.unpack("<HH", raw[26:30])
        return width & 0x3FFF, height & 0x3FFF
    raise ValueError("a WebP image without a VP8, VP8L or VP8X header")


def _jpeg_size(raw: bytes) -> tuple[int, int]:
    at = 2
    while at + 9 <= len(raw):
        if raw[at] != 0xFF:
            raise ValueError("a JPEG image with a broken marker")
        marker = raw[at + 1]
        if marker in (0xD8, 0x01) or 0xD0 <= marker <= 0xD7 or marker == 0xFF:  # markers without a length
            at += 1 if marker == 0xFF else 2
            continue
        # SOF0..SOF15 carry the frame size, except DHT (C4), JPG (C8) and DAC (CC)
        if 0xC0 <= marker <= 0xCF and marker not in (0xC4, 0xC8, 0xCC):
            height, width = struct.unpack(">HH", raw[at + 5:at + 9])
            return width, height
        at += 2 + struct.unpack(">H", raw[at + 2:at + 4])[0]
    raise ValueError("a JPEG image without a frame header")
