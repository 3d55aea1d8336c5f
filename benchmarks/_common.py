"""Shared bits of the benchmarks: quiet-machine check, medians and a plain table."""

from __future__ import annotations

import contextlib
import os
import statistics
import time
from collections.abc import Callable

import psutil


def other_cpu_percent(interval: float = 0.5) -> float:
    """CPU use of every process but this one and its children during `interval`, in percent of one core."""
    # Our own worker processes (a DataLoader's) are part of the measurement, not other load.
    ours = {os.getpid()} | {c.pid for c in psutil.Process().children(recursive=True)}
    procs = [p for p in psutil.process_iter() if p.pid not in ours]
    for p in procs:
        with contextlib.suppress(psutil.Error):
            p.cpu_percent(None)
    time.sleep(interval)
    total = 0.0
    for p in procs:
        with contextlib.suppress(psutil.Error):
            total += p.cpu_percent(None)
    return total


def timed(fn: Callable[[], object], repeats: int) -> tuple[list[float], float]:
    """Wall times of `repeats` calls of `fn`, and the other processes' CPU use right after."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return times, other_cpu_percent(0.3)


def median(values: list[float]) -> float:
    return statistics.median(values)


def table(rows: list[list[str]], header: list[str]) -> str:
    widths = [max(len(str(x)) for x in col) for col in zip(header, *rows, strict=True)]
    line = lambda cells: "  ".join(str(c).rjust(w) for c, w in zip(cells, widths, strict=True))  # noqa: E731
    return "\n".join([line(header), line(["-" * w for w in widths]), *map(line, rows)])
