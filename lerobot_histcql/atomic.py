"""Whole-or-nothing file writes: every file the project writes in place goes through here.

A reader (a resumed trainer, the study's report, a second study process) sees either the old file or
the new one, never a half-written one: the bytes go to a hidden sibling in the same folder, which
one `os.replace` then moves over the target. A failure, a full disk or a signal leaves the target
untouched and removes the sibling.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any


@contextmanager
def atomic_path(path: Path | str) -> Iterator[Path]:
    """A temporary sibling of `path` to write to, moved over `path` when the block succeeds."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def atomic_write(path: Path | str, data: str | bytes) -> None:
    """Write `data` (text as UTF-8) to `path` whole or not at all."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data.encode() if isinstance(data, str) else data)


def atomic_write_json(path: Path | str, data: Any, indent: int | None = 2) -> None:
    """`data` as JSON (values JSON lacks written with `str`), whole or not at all."""
    atomic_write(path, json.dumps(data, indent=indent, default=str))
