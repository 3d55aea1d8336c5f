"""Loss terms averaged over a log window on the training device, and the stop on non-finite values.

Per update the loss and every tensor the policy reports are stacked into one vector, added to the
window's sums and tested with `isfinite`; the step of each term's first non-finite value is kept on
the device too. The host reads them (one sync) only at log time and before a checkpoint is written,
so a diverged run stops naming the step and the term, and its last written checkpoint is a good one.
"""

from __future__ import annotations

import torch


class NonFiniteTrainingError(RuntimeError):
    """A loss term or a parameter became NaN or infinite."""


class WindowMetrics:
    """Sums of the loss terms since the last read, and the first non-finite step of each term."""

    def __init__(self, device: torch.device) -> None:
        self.device = device
        self.names: list[str] = []
        self.sums = torch.zeros(0, device=device)
        self.first_non_finite = torch.zeros(0, dtype=torch.long, device=device)
        self.count = 0

    def add(self, step: int, loss: torch.Tensor, info: dict | None) -> None:
        terms = {"loss": loss.detach()}
        terms |= {k: v.detach() for k, v in (info or {}).items() if isinstance(v, torch.Tensor)}
        if not self.names:
            self.names = list(terms)
            self.sums = torch.zeros(len(self.names), device=self.device)
            self.first_non_finite = torch.full((len(self.names),), -1, dtype=torch.long, device=self.device)
        values = torch.stack([terms[name].float().reshape(()) for name in self.names])
        self.sums += values
        self.first_non_finite.masked_fill_(~torch.isfinite(values) & (self.first_non_finite < 0), step)
        self.count += 1

    def raise_if_non_finite(self, checkpoint_hint: str) -> None:
        """Raise naming every term that went non-finite and its first step (one host sync)."""
        first = dict(zip(self.names, self.first_non_finite.tolist(), strict=True))
        bad = {name: step for name, step in first.items() if step >= 0}
        if bad:
            step = min(bad.values())
            terms = ", ".join(
                f"'{name}' (from step {s})" for name, s in sorted(bad.items(), key=lambda x: x[1])
            )
            raise NonFiniteTrainingError(
                f"training diverged at step {step}: non-finite loss terms {terms}; {checkpoint_hint}"
            )

    def read(self) -> dict[str, float]:
        """Window means as floats (one host sync), then start a new window."""
        means = (self.sums / max(self.count, 1)).tolist()
        self.sums.zero_()
        self.count = 0
        return dict(zip(self.names, means, strict=True))


def raise_if_parameters_non_finite(policy: torch.nn.Module, step: int, checkpoint_hint: str) -> None:
    """Raise naming the first parameter holding a NaN or infinity (one host sync)."""
    named = [(name, p) for name, p in policy.named_parameters()]
    finite = torch.stack([torch.isfinite(p).all() for _, p in named]).tolist() if named else []
    bad = [name for (name, _), ok in zip(named, finite, strict=True) if not ok]
    if bad:
        more = f" and {len(bad) - 1} more" if len(bad) > 1 else ""
        raise NonFiniteTrainingError(
            f"training diverged by step {step}: parameter '{bad[0]}'{more} is non-finite; {checkpoint_hint}"
        )
