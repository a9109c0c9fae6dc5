"""Results on disk: `episodes.jsonl` appended and flushed per episode, summaries written atomically.

A run killed mid-write leaves at most one torn last line; loading drops it (and truncates the file there) so that a
resumed run appends cleanly and records every episode exactly once. A complete line that is not a record (an edited
or damaged file) is an error naming its line, and the file is left as it was.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from pydantic import ValidationError

from icprl_core.models import EpisodeRecord
from icprl_core.validation import first_error

EPISODES = "episodes.jsonl"
CONFIG = "config.json"  # the run's BenchConfig, beside its episodes


class CorruptResults(ValueError):
    """A complete line of a results file that is not an episode record."""


def episode_key(record: EpisodeRecord) -> tuple[str, str, int]:
    return record.env, record.task_id, record.run


class ResultsFile:
    def __init__(self, path: Path) -> None:
        self.path = Path(path)

    def load(self) -> list[EpisodeRecord]:
        """The complete records so far; a torn final line is cut off the file."""
        if not self.path.exists():
            return []
        data = self.path.read_bytes()
        records, good_until, offset = [], 0, 0
        for number, line in enumerate(data.splitlines(keepends=True), start=1):
            offset += len(line)
            if not line.endswith(b"\n"):
                break  # torn by a kill: everything before it stands
            if line.strip():
                try:
                    records.append(EpisodeRecord.model_validate_json(line))
                except ValidationError as exc:
                    reason = first_error(exc)
                    raise CorruptResults(f"{self.path}, line {number}: not an episode record ({reason}); nothing was "
                                         "changed: repair or remove that line, or start another --out") from None
            good_until = offset
        if good_until < len(data):
            with open(self.path, "r+b") as handle:
                handle.truncate(good_until)
        return records

    def append(self, records: list[EpisodeRecord]) -> None:
        text = "".join(record.model_dump_json() + "\n" for record in records)  # the batch goes in one write
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with open(self.path, "a", encoding="utf-8") as handle:
            handle.write(text)
            handle.flush()
            os.fsync(handle.fileno())


def atomic_write(path: Path, data: str | bytes) -> None:
    """Write a file so that readers see the old or the new content, never half of it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data.encode() if isinstance(data, str) else data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
