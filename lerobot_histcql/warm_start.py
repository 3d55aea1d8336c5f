"""The one rule about a BC warm start's evaluations: they measure BC, not the method.

A CQL-family actor may be trained by behaviour cloning for its first `bc_start_steps` updates.
Rollouts evaluated at or before that step are kept in the logs (and shaded in the figures) but left
out of a run's maximum success and of its `best` checkpoint. The trainer marks them from the step,
so a resumed run marks them too; the study reads the mark.
"""

from __future__ import annotations

from collections.abc import Iterable

WARM_START_KEY = "warm_start"


def is_warm_start(step: int, bc_start_steps: int) -> bool:
    """Whether an evaluation at `step` falls in the BC warm start."""
    return step <= bc_start_steps


def method_evaluations(evaluations: Iterable[dict]) -> list[dict]:
    """The evaluations that measure the method: those not marked as made during the warm start."""
    return [e for e in evaluations if not e.get(WARM_START_KEY)]


def warm_start_end(evaluations: Iterable[dict]) -> int | None:
    """The step of the last warm-start evaluation, or None when there was none."""
    return max((e["step"] for e in evaluations if e.get(WARM_START_KEY)), default=None)


def method_max_success(evaluations: Iterable[dict]) -> float | None:
    """A run's maximum success over the evaluations that measure the method."""
    return max((e["success_rate"] for e in method_evaluations(evaluations)), default=None)
