"""`icprl serve`: a local VLM behind the OpenAI chat-completions API, on 127.0.0.1 only."""

from __future__ import annotations

import logging
from pathlib import Path

import click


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
def serve(model_path: Path, port: int, name: str | None, device: str, dtype: str, max_batch: int,
          batch_wait_ms: float, max_new_tokens: int, threads: int | None) -> None:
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
    server = ChatServer(model, name or model_path.resolve().name, port, max_batch=max_batch,
                        batch_wait_s=batch_wait_ms / 1000, max_new_tokens=max_new_tokens)
    click.echo(f"serving {server.name} at {server.url} (loopback only; Ctrl-C stops)", err=False)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.server_close()
