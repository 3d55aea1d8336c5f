"""The one error type conversions raise for bad input; the CLI prints it as one line and exits 2."""

from __future__ import annotations

from pathlib import Path


class ConversionError(Exception):
    """Bad input, located as precisely as we can: the file, then the demo, then the key."""

    def __init__(
        self, message: str, file: Path | str | None = None, demo: str | None = None, key: str | None = None
    ):
        self.file, self.demo, self.key, self.reason = file, demo, key, message
        where = [str(file)] if file is not None else []
        if demo is not None:
            where.append(f"demo {demo!r}")
        if key is not None:
            where.append(f"key {key!r}")
        super().__init__(": ".join([*where, message]) if where else message)
