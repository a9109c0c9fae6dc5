"""The wire form of a `Prompt` in the OpenAI chat-completions API, both ways.

The client encodes (system message; one user message whose parts are, per image, a `Image i: label.` text part and the
image as a base64 PNG data URL, then the prompt text); the loopback server decodes the same shape back into a `Prompt`.
Keeping both directions here means a prompt crosses the wire unchanged.
"""

from __future__ import annotations

import base64
import binascii
import io
import re
import struct
from typing import Any

import numpy as np
from PIL import Image, UnidentifiedImageError

from icprl_core.prompting import Prompt, PromptImage

from icprl_models_openai.limits import image_size

_LABEL = re.compile(r"^Image (\d+): (.*)\.$", re.DOTALL)
_DATA_URL = re.compile(r"^data:image/[a-zA-Z0-9.+-]+;base64,(.*)$", re.DOTALL)
MAX_IMAGE_PIXELS = 4096 * 4096  # a decoded image larger than this is refused, not allocated


class MessageError(ValueError):
    """Chat messages that do not describe a prompt this backend can run; the text says what was wrong."""


def png_data_url(pixels: np.ndarray) -> str:
    """An RGB array as a `data:image/png;base64,...` URL (PNG is lossless, so the model sees the exact pixels)."""
    buffer = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(pixels, dtype=np.uint8)).convert("RGB").save(buffer, format="PNG")
    return "data:image/png;base64," + base64.b64encode(buffer.getvalue()).decode("ascii")


def to_messages(prompt: Prompt, encoded: dict[int, str] | None = None) -> list[dict[str, Any]]:
    """The chat messages of a prompt: its images, each after its label, then its text.

    `encoded` memoizes data URLs by array identity across the prompts of one batch (the queries of a search decision
    share their observation); it must not outlive the arrays, so callers keep it for one call only."""
    encoded = {} if encoded is None else encoded
    parts: list[dict[str, Any]] = []
    for i, image in enumerate(prompt.images):
        if id(image.pixels) not in encoded:
            encoded[id(image.pixels)] = png_data_url(image.pixels)
        parts.append({"type": "text", "text": f"Image {i + 1}: {image.label}."})
        parts.append({"type": "image_url", "image_url": {"url": encoded[id(image.pixels)]}})
    parts.append({"type": "text", "text": prompt.text})
    messages: list[dict[str, Any]] = [{"role": "system", "content": prompt.system}] if prompt.system else []
    messages.append({"role": "user", "content": parts})
    return messages


def decode_image(url: str, max_pixels: int = MAX_IMAGE_PIXELS, budget: int | None = None) -> np.ndarray:
    """The RGB pixels of a base64 data URL; remote URLs are refused (the server fetches nothing). The pixel size is
    read from the image's header and checked before anything is decoded, so a decompression bomb (a few KB of PNG
    that would decode to gigabytes) costs nothing. `budget`: the pixels left of the request's limit."""
    match = _DATA_URL.match(url)
    if not match:
        raise MessageError(f"image_url must be a base64 data URL (data:image/...;base64,...), got {url[:40]!r}")
    try:
        raw = base64.b64decode(match.group(1), validate=True)
    except (binascii.Error, ValueError) as exc:
        raise MessageError(f"image_url does not hold valid base64: {exc}") from None
    try:
        kind, width, height = image_size(raw)
    except (ValueError, struct.error) as exc:
        raise MessageError(f"image_url does not hold a readable image: {exc}") from None
    _check_pixels(kind, width, height, max_pixels, budget)
    try:
        with Image.open(io.BytesIO(raw), formats=[kind]) as image:
            _check_pixels(kind, image.width, image.height, max_pixels, budget)  # what PIL will decode, if it differs
            return np.asarray(image.convert("RGB"))
    except MessageError:
        raise
    except (UnidentifiedImageError, OSError, ValueError, SyntaxError, EOFError, Image.DecompressionBombError,
            struct.error) as exc:  # PIL's ways to fail
        raise MessageError(f"image_url does not hold a readable image: {exc}") from None


def _check_pixels(kind: str, width: int, height: int, max_pixels: int, budget: int | None) -> None:
    if width * height > max_pixels:
        raise MessageError(f"a {kind} image of {width}x{height} pixels is over the limit of {max_pixels} pixels "
                           "(--max-image-pixels)")
    if budget is not None and width * height > budget:
        raise MessageError(f"a {kind} image of {width}x{height} pixels is over the {max(budget, 0)} pixels left of "
                           "the request's limit (--max-request-pixels)")


def from_messages(messages: list[dict[str, Any]], max_pixels: int = MAX_IMAGE_PIXELS,
                  max_total_pixels: int | None = None) -> Prompt:
    """The prompt that chat messages describe: system messages make the system text, user messages the text and the
    images. An image's label is the `Image i: label.` text part right before it, as `to_messages` writes it. Every
    image is marked `keep`: the sender already chose which to send, and the receiver must not drop any. `max_pixels`
    limits each image and `max_total_pixels` all of them together, both checked from each image's header before it
    is decoded."""
    system: list[str] = []
    texts: list[str] = []
    images: list[PromptImage] = []
    for message in messages:
        if not isinstance(message, dict):
            raise MessageError("each message must be an object with a role and content")
        role, content = message.get("role"), message.get("content")
        if role == "system":
            system.append(_plain_text(content))
        elif role == "user":
            _read_user_parts(content, texts, images, max_pixels, max_total_pixels)
        else:
            raise MessageError(f"only system and user messages are supported, got role {role!r}")
    if not texts and not images:
        raise MessageError("the messages hold no user content")
    return Prompt(system="\n\n".join(system), text="\n\n".join(texts), images=images)


def _plain_text(content: Any) -> str:
    if isinstance(content, str):
        return content
    if isinstance(content, list) and all(isinstance(p, dict) and p.get("type") == "text" for p in content):
        return "\n\n".join(str(p.get("text", "")) for p in content)
    raise MessageError("a system message must be text")


def _read_user_parts(content: Any, texts: list[str], images: list[PromptImage], max_pixels: int,
                     max_total_pixels: int | None) -> None:
    if isinstance(content, str):
        texts.append(content)
        return
    if not isinstance(content, list):
        raise MessageError("user content must be a string or a list of parts")
    pending: str | None = None  # a label text part, kept until we see whether an image follows it
    for part in content:
        kind = part.get("type") if isinstance(part, dict) else None
        if kind == "text":
            if pending is not None:
                texts.append(pending)
            text = str(part.get("text", ""))
            pending = text if _LABEL.match(text) else None
            if pending is None:
                texts.append(text)
        elif kind == "image_url":
            url = part.get("image_url")
            url = url.get("url") if isinstance(url, dict) else url
            if not isinstance(url, str):
                raise MessageError("an image_url part needs image_url.url")
            match = _LABEL.match(pending) if pending is not None else None
            label = match.group(2) if match else f"image {len(images) + 1}"
            used = sum(image.pixels.shape[0] * image.pixels.shape[1] for image in images)
            left = None if max_total_pixels is None else max_total_pixels - used
            pixels = decode_image(url, max_pixels, left)
            images.append(PromptImage(label=label, pixels=pixels, keep=True))  # the sender chose it
            pending = None
        else:
            raise MessageError(f"unsupported content part type {kind!r} (text and image_url are)")
    if pending is not None:
        texts.append(pending)


def reply_texts(response: dict[str, Any]) -> list[str]:
    """The text of each choice of a chat completion, in choice order; a choice with no text (a refusal, a tool call)
    is the empty string, which no codec parses."""
    choices = [c for c in response.get("choices") or [] if isinstance(c, dict)]
    choices.sort(key=lambda c: c.get("index", 0) if isinstance(c.get("index"), int) else 0)
    texts = []
    for choice in choices:
        message = choice.get("message")
        content = message.get("content") if isinstance(message, dict) else None
        if isinstance(content, list):  # some servers answer in parts
            content = "".join(str(p.get("text", "")) for p in content if isinstance(p, dict))
        texts.append(content if isinstance(content, str) else "")
    return texts
