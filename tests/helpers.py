"""Small helpers shared by tests."""

import sys
from pathlib import Path


def console_script(name: str) -> str:
    """Path of an installed console script of this environment (tests may run without .venv/bin on PATH)."""
    path = Path(sys.executable).parent / name
    if not path.exists():
        raise FileNotFoundError(f"{name} is not installed next to {sys.executable}: run `make install`")
    return str(path)
