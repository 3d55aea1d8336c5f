"""Reading a spec's mappings so that every error names the file and the key."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any


class SpecError(ValueError):
    """A study file that cannot be run; the message names the file and the key."""


class SpecReader:
    """Reads one mapping of the spec, naming the file and the key in every error."""

    def __init__(self, path: Path, where: str, data: Any, allowed: set[str]) -> None:
        if not isinstance(data, dict):
            raise SpecError(f"{path}: {where} must be a mapping, got {type(data).__name__}")
        unknown = sorted(set(data) - allowed)
        if unknown:
            raise SpecError(f"{path}: {where} has unknown key(s) {unknown}; allowed: {sorted(allowed)}")
        self.path, self.where, self.data = path, where, data

    def get(
        self,
        key: str,
        kind: type | tuple[type, ...],
        default: Any = ...,
        check: Callable[[Any], bool] | None = None,
    ) -> Any:
        """`data[key]` of type `kind` passing `check`; `default` when absent (required without one)."""
        if key not in self.data:
            if default is ...:
                raise SpecError(f"{self.path}: {self.where}.{key} is required")
            return default
        value = self.data[key]
        if isinstance(value, bool) and kind in (int, float, (int, float)):
            raise SpecError(f"{self.path}: {self.where}.{key} must be a number, got {value!r}")
        if kind is float and isinstance(value, int):
            value = float(value)
        if not isinstance(value, kind):
            raise SpecError(f"{self.path}: {self.where}.{key} has the wrong type: {value!r}")
        if check is not None and not check(value):
            raise SpecError(f"{self.path}: {self.where}.{key} has an invalid value: {value!r}")
        return value

    def fail(self, key: str, message: str) -> SpecError:
        return SpecError(f"{self.path}: {self.where}.{key}: {message}")


def listify(value: Any) -> list:
    return list(value) if isinstance(value, list) else [value]


def positive(n: float) -> bool:
    return n > 0


def non_negative(n: float) -> bool:
    return n >= 0
