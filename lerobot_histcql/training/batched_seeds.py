"""Batched seeds: S seeds of one policy configuration trained as ONE batched computation.

A study trains every configuration on several seeds. Those runs differ only in their initial weights, their
minibatches and their random draws, so S of them can share one computation: every parameter and buffer of
the S policies is stacked along a new leading seed axis (`torch.func.stack_module_state`), and one update
evaluates

    grads_s, (loss_s, info_s) = grad_and_value(L)(theta_s; batch_s)    for s = 1..S, as one `vmap`,

with L(theta; batch) = `functional_call(policy, theta, (batch,))[0]`, the loss `policy.forward` returns.
One optimizer then steps the stacked tensors. Adam is elementwise, so one Adam over the stacked parameters
(the policy's own parameter groups and learning rates, `get_optim_params`, mapped by parameter name) is S
separate Adams; gradient-norm clipping is not elementwise, so it is done per seed
(`clip_grad_norm_per_seed_`).

Each policy's own parameters and buffers become views into the stacked tensors (`SeedBatch`), so everything
per-seed keeps working on each policy unchanged and writes through to the stacked storage: `update()` (the
target critics' soft update, the `num_updates` counter), `select_action`, `save_pretrained`.

Random draws inside the losses (actor samples, uniform CQL actions) are independent per seed with
`randomness="different"` (training). With `randomness="same"` every seed gets the draws one unbatched run
would make from the same RNG state, which is what lets the tests compare a batched update with S separate
ones. Inside the transforms the critics run `EnsembleMLP.plain_forward` (their fast custom autograd
function has no vmap rule), so batched and separate updates agree up to float rounding, not bit for bit.
PyTorch has no vmap rule for its LSTM / GRU kernels either: under vmap it runs them once per seed (a
performance warning says so), correct but not batched.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import torch
from lerobot.optim.optimizers import OptimizerConfig
from lerobot.utils.random_utils import set_seed
from torch import Tensor
from torch.func import functional_call, grad_and_value, stack_module_state, vmap

from lerobot_histcql.policies.base import HistcqlPolicy


def seed_policies[P: HistcqlPolicy](make: Callable[[], P], seeds: Sequence[int]) -> list[P]:
    """One policy per seed, each built by `make()` right after `set_seed(seed)`: the weights a separate run
    of that seed starts from (the fast trainer seeds first and draws nothing random before building its
    policy)."""
    policies = []
    for seed in seeds:
        set_seed(seed)
        policies.append(make())
    return policies


def stack_batches(batches: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """S batches (one per seed, the same keys and shapes) -> one batch of [S, B, ...] tensors.

    Values that are not tensors (a LeRobot batch's `task` strings) cannot carry a seed axis: they are taken
    from the first batch, so they must be the same in all of them.
    """
    first = batches[0]
    if any(b.keys() != first.keys() for b in batches):
        raise ValueError("the seeds' batches must have the same keys")
    stacked: dict[str, Any] = {}
    for key, value in first.items():
        if isinstance(value, Tensor):
            stacked[key] = torch.stack([b[key] for b in batches])
        elif any(b[key] != value for b in batches[1:]):
            raise ValueError(f"batch key {key!r} is not a tensor and differs between the seeds' batches")
        else:
            stacked[key] = value
    return stacked


def clip_grad_norm_per_seed_(grads: Sequence[Tensor], max_norm: float) -> Tensor:
    """`torch.nn.utils.clip_grad_norm_` for each seed of stacked gradients [S, ...], in place.

    Seed s's gradients are scaled by min(1, max_norm / (||g_s|| + 1e-6)), ||g_s|| the 2-norm over all of
    its parameters' gradients, the formula of `clip_grad_norm_`. Returns the norms before clipping, [S].
    """
    s = grads[0].shape[0]
    per_tensor = torch.stack([torch.linalg.vector_norm(g.reshape(s, -1), dim=1) for g in grads], dim=1)
    total = torch.linalg.vector_norm(per_tensor, dim=1)
    coef = (max_norm / (total + 1e-6)).clamp(max=1.0)
    for g in grads:
        g.mul_(coef.view(s, *([1] * (g.dim() - 1))).to(g.dtype))
    return total


class SeedBatch:
    """S policies of one configuration trained together: one batched update for all seeds.

    `policies` must share their type and architecture (the same parameter names and shapes); build them with
    `seed_policies`, on the training device (moving a policy afterwards would replace its parameters by
    copies that are no longer views). `optimizer_config` defaults to the policy's preset (what
    `lerobot-train` and the fast trainer use); its `grad_clip_norm` is applied per seed. `randomness` is
    `torch.func.vmap`'s: "different" (independent draws per seed) for training, "same" for tests.
    """

    def __init__(
        self,
        policies: Sequence[HistcqlPolicy],
        optimizer_config: OptimizerConfig | None = None,
        randomness: str = "different",
    ) -> None:
        if not policies:
            raise ValueError("a SeedBatch needs at least one policy")
        self.policies = list(policies)
        first = self.policies[0]
        _check_same_structure(self.policies)
        # The module `functional_call` runs; every tensor it reads is substituted, its own are never used.
        self.base = copy.deepcopy(first)
        self.base.metrics_as_floats = False  # metrics stay tensors: `.tolist()` cannot run under vmap
        params, buffers = stack_module_state(self.policies)
        # Plain leaves: gradients come from torch.func.grad, not from autograd on these tensors.
        self.params: dict[str, Tensor] = {k: v.detach() for k, v in params.items()}
        self.buffers: dict[str, Tensor] = {k: v.detach() for k, v in buffers.items()}
        for s, policy in enumerate(self.policies):
            # `.data` keeps each Parameter object (the policy's own references to it, an RNN's flat weight
            # list) and makes it a view of row s of the stacked tensor.
            for name, p in policy.named_parameters():
                p.data = self.params[name][s]
            for name, b in policy.named_buffers():
                b.data = self.buffers[name][s]
        self.trainable = [n for n, p in first.named_parameters() if p.requires_grad]
        self.optimizer_config = optimizer_config or first.config.get_optimizer_preset()
        self.grad_clip_norm = float(getattr(self.optimizer_config, "grad_clip_norm", 0.0) or 0.0)
        self.optimizer = self.optimizer_config.build(self._param_groups())
        self.randomness = randomness

    @property
    def num_seeds(self) -> int:
        return len(self.policies)

    def _param_groups(self) -> list[dict]:
        """The first policy's `get_optim_params` groups (learning rates, names), over the stacked tensors."""
        first = self.policies[0]
        names = {id(p): n for n, p in first.named_parameters()}
        groups = first.get_optim_params()
        if not isinstance(groups, list) or not all(isinstance(g, dict) for g in groups):
            raise TypeError(f"{first.config.type}: get_optim_params must give a list of parameter groups")
        return [{**g, "params": [self.params[names[id(p)]] for p in g["params"]]} for g in groups]

    def _loss(
        self, trainable: dict[str, Tensor], fixed: dict[str, Tensor], batch: dict[str, Any]
    ) -> tuple[Tensor, dict[str, Tensor]]:
        """One seed's loss and metrics: `policy.forward(batch)` with that seed's parameters and buffers."""
        loss, info = functional_call(self.base, (trainable, fixed), (batch,))
        return loss, info

    def update(self, batch: Mapping[str, Any]) -> tuple[Tensor, dict[str, Tensor]]:
        """One optimizer step of every seed, seed s on `batch[key][s]` (a `stack_batches` batch).

        What a separate run's step does, for all seeds at once: gradients of the loss (all seeds in one
        vmap), per-seed gradient clipping, the optimizer step, then each policy's `update()`. Returns the
        losses [S] and the metrics, each [S].
        """
        self.base.train(self.policies[0].training)
        tensors = {k: v for k, v in batch.items() if isinstance(v, Tensor)}
        constants = {k: v for k, v in batch.items() if not isinstance(v, Tensor)}
        trainable = {n: self.params[n] for n in self.trainable}
        fixed = {n: p for n, p in self.params.items() if n not in trainable} | self.buffers

        def loss(tr: dict[str, Tensor], fx: dict[str, Tensor], bt: dict[str, Tensor]):
            return self._loss(tr, fx, bt | constants)

        step = vmap(grad_and_value(loss, has_aux=True), randomness=self.randomness)
        grads, (losses, info) = step(trainable, fixed, tensors)
        if self.grad_clip_norm > 0:
            clip_grad_norm_per_seed_(list(grads.values()), self.grad_clip_norm)
        for name, g in grads.items():
            self.params[name].grad = g
        self.optimizer.step()
        self.optimizer.zero_grad(set_to_none=True)
        for policy in self.policies:
            policy.update()
        return losses.detach(), info

    # ---- per-seed optimizer state (checkpoints of a seed as a separate run's) ------------------------

    def _parameter_pairs(self, optimizer: torch.optim.Optimizer) -> list[tuple[Tensor, Tensor]]:
        """(stacked parameter, the parameter `optimizer` holds in its place), both optimizers' groups in
        order: `optimizer` must be one seed's, built from its policy's `get_optim_params` as ours is."""
        mine = [p for g in self.optimizer.param_groups for p in g["params"]]
        theirs = [p for g in optimizer.param_groups for p in g["params"]]
        if len(mine) != len(theirs) or any(a.shape[1:] != b.shape for a, b in zip(mine, theirs, strict=True)):
            raise ValueError("the optimizer's parameter groups are not a seed's of this SeedBatch")
        return list(zip(mine, theirs, strict=True))

    def copy_optimizer_state_to(self, seed: int, optimizer: torch.optim.Optimizer) -> None:
        """Seed `seed`'s slice of the stacked optimizer's state into `optimizer` (that seed's own), as
        copies: what a separate run of the seed would hold, for its checkpoint.

        Every state entry is elementwise (seed axis first) but Adam's `step` counter, which all seeds
        share (they step together)."""
        for stacked, param in self._parameter_pairs(optimizer):
            state = self.optimizer.state.get(stacked)
            if not state:
                optimizer.state.pop(param, None)
                continue
            optimizer.state[param] = {
                k: (v.clone() if k == "step" else v[seed].clone())
                if isinstance(v, Tensor)
                else copy.deepcopy(v)
                for k, v in state.items()
            }

    def load_optimizer_states(self, optimizers: Sequence[torch.optim.Optimizer]) -> None:
        """The seeds' own optimizer states (resumed from their checkpoints), stacked into ours; the
        inverse of `copy_optimizer_state_to`. The seeds must be at the same step."""
        if len(optimizers) != self.num_seeds:
            raise ValueError(f"{len(optimizers)} optimizers for {self.num_seeds} seeds")
        pairs = [self._parameter_pairs(o) for o in optimizers]
        for i, (stacked, _) in enumerate(pairs[0]):
            states = [o.state.get(seed_pairs[i][1]) for o, seed_pairs in zip(optimizers, pairs, strict=True)]
            if not any(states):
                continue
            if not all(states) or any(st.keys() != states[0].keys() for st in states):
                raise ValueError(
                    "the seeds' optimizer states differ in which parameters or entries they hold"
                )
            stacked_state = {}
            for k, v in states[0].items():
                if k == "step" or not isinstance(v, Tensor):
                    if any(not _same(st[k], v) for st in states[1:]):
                        raise ValueError(f"the seeds' optimizers are at different '{k}'")
                    stacked_state[k] = v.clone() if isinstance(v, Tensor) else copy.deepcopy(v)
                else:
                    stacked_state[k] = torch.stack([st[k] for st in states]).to(stacked.device)
            self.optimizer.state[stacked] = stacked_state


def _same(a: Any, b: Any) -> bool:
    return torch.equal(a, b) if isinstance(a, Tensor) else a == b


def _check_same_structure(policies: Sequence[HistcqlPolicy]) -> None:
    """The policies must be one type with the same parameter and buffer names, shapes and dtypes."""

    def layout(policy: HistcqlPolicy) -> tuple:
        tensors = [*policy.named_parameters(), *policy.named_buffers()]
        return type(policy), [(n, tuple(t.shape), t.dtype, t.device) for n, t in tensors]

    reference = layout(policies[0])
    for s, policy in enumerate(policies[1:], start=1):
        if layout(policy) != reference:
            raise ValueError(f"policy {s} differs from policy 0 in type or parameter layout")
