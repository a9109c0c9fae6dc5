"""`icprl serve`: a local VLM behind the OpenAI chat-completions API, on 127.0.0.1 only."""

from __future__ import annotations

import logging
from pathlib import Path

import click

from icprl_models_openai.limits import Limits

DEFAULTS = Limits()


@click.command()
@click.option("--model", "model_path", required=True, type=click.Path(exists=True, file_okay=False, path_type=Path),
              help="A local model folder (transformers format).")
@click.option("--port", type=click.IntRange(0, 65535), default=8000, show_default=True, help="0 picks a free port.")
@click.option("--name", default=None, help="The model name the API reports. Default: the folder's name.")
@click.option("--device", default="cpu", show_default=True)
@click.option("--dtype", default="float32", show_default=True)
@click.option("--max-batch", type=click.IntRange(min=1), default=8, show_default=True,
              help="Requests generated together at most.")
@click.option("--batch-wait-ms", type=click.FloatRange(min=0), default=10.0, show_default=True,
              help="How long the first request of a batch waits for others.")
@click.option("--max-new-tokens", type=click.IntRange(min=1), default=512, show_default=True,
              help="Cap on each request's max_tokens.")
@click.option("--threads", type=click.IntRange(min=1), default=None,
              help="CPU threads for torch (default: torch's choice; 1 is fastest on a busy machine).")
@click.option("--max-body-mb", type=click.FloatRange(min=0, min_open=True), default=DEFAULTS.max_body_bytes / 2**20,
              show_default=True, help="Largest request body (413 over it).")
@click.option("--max-request-s", type=click.FloatRange(min=0, min_open=True), default=DEFAULTS.max_request_s,
              show_default=True, help="Time budget of a request, queue included: then its generation is cut "
              "(finish_reason length) or it gets 408.")
@click.option("--max-queue", type=click.IntRange(min=1), default=DEFAULTS.max_queue, show_default=True,
              help="Requests waiting for the model at most (429 with Retry-After beyond).")
@click.option("--max-images", type=click.IntRange(min=1), default=DEFAULTS.max_images, show_default=True,
              help="Images per request.")
@click.option("--max-image-pixels", type=click.IntRange(min=1), default=DEFAULTS.max_image_pixels,
              show_default=True, help="Width x height of each image, read from its header before decoding.")
@click.option("--max-request-pixels", type=click.IntRange(min=1), default=DEFAULTS.max_request_pixels,
              show_default=True, help="Pixels of all images of a request together, each read from its header.")
@click.option("--max-prompt-chars", type=click.IntRange(min=1), default=DEFAULTS.max_prompt_chars,
              show_default=True, help="Characters of text per request, counted before tokenizing.")
@click.option("--max-request-tokens", type=click.IntRange(min=1), default=None,
              help="n x max_tokens per request. Default: 32 x --max-new-tokens.")
@click.option("--read-timeout-s", type=click.FloatRange(min=0, min_open=True), default=DEFAULTS.read_timeout_s,
              show_default=True, help="A client that sends nothing for this long is answered 408 or disconnected.")
def serve(model_path: Path, port: int, name: str | None, device: str, dtype: str, max_batch: int,
          batch_wait_ms: float, max_new_tokens: int, threads: int | None, max_body_mb: float, max_request_s: float,
          max_queue: int, max_images: int, max_image_pixels: int, max_request_pixels: int, max_prompt_chars: int,
          max_request_tokens: int | None, read_timeout_s: float) -> None:
    """Serve a local VLM through the OpenAI chat-completions API on 127.0.0.1 (reach it from another machine
    through an SSH tunnel)."""
    try:
        from icprl_models_hf.chat import ChatModel
    except ImportError as exc:
        raise click.ClickException(
            f"icprl serve needs the transformers backend ({exc}); install icprl-models-openai[server]"
        ) from None
    from icprl_models_openai.server import ChatServer

    if threads is not None:
        import torch

        torch.set_num_threads(threads)

    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    model = ChatModel(str(model_path), device=device, dtype=dtype)
    limits = Limits(max_body_bytes=int(max_body_mb * 2**20), max_request_s=max_request_s, max_queue=max_queue,
                    max_images=max_images, max_image_pixels=max_image_pixels, max_request_pixels=max_request_pixels,
                    max_prompt_chars=max_prompt_chars,
                    max_request_tokens=max_request_tokens, read_timeout_s=read_timeout_s)
    server = ChatServer(model, name or model_path.resolve().name, port, max_batch=max_batch,
                        batch_wait_s=batch_wait_ms / 1000, max_new_tokens=max_new_tokens, limits=limits)
    click.echo(f"serving {server.name} at {server.url} (loopback only; Ctrl-C stops)", err=False)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.server_close()
