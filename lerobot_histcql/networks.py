"""Shared network building blocks for every policy in this package.

Written once and composed by the policy types (bc, bc_rnn, the CQL, Cal-QL and IQL families):

- `mlp`: a plain ReLU multi-layer perceptron; `StateValue`: V(z), an `mlp` with one output (IQL).
- `EnsembleMLP` / `CriticEnsemble`: E critics evaluated as ONE batched computation (`torch.baddbmm` over
  stacked weights), so two critics cost one kernel per layer instead of two; its hand-written backward
  sits next to `EnsembleMLP.reference_forward`, the same function in plain autograd ops.
- `TanhGaussianActor`: the SAC actor of robomimic's CQL (tanh-squashed diagonal Gaussian).
- `ActionHead`: the behaviour-cloning heads (deterministic, Gaussian, GMM).
- History encoders: `StackEncoder` (the CQL-EXT window, flattened), `RNNEncoder` (LSTM or GRU), and
  `IdentityEncoder` (plain CQL / BC: the current observation only).
- Cameras: `VisualCore` (robomimic's: conv trunk -> `SpatialSoftmax` keypoints -> linear projection, with
  `CropRandomizer`'s random crop in training and centre crop in evaluation), `CameraEncoder` (every camera
  of a batch of frames through one `VisualCore` call) and `CameraHistoryEncoder`, which puts a
  `CameraEncoder` in front of any history encoder above: each frame of a window becomes the flat vector
  [camera features, low-dimensional inputs] that the history encoder reads. A frozen `CameraEncoder`
  (`freeze`) always runs in evaluation mode; `CameraFrames` may then carry its features of each frame
  (a trainer's cache, `encoded_camera_key`) instead of the frames.

Conventions: observations are flat vectors (the policy concatenates its `observation.*` features; camera
frames are encoded into such vectors first), actions live in [-1, 1] (the pre-processor maps them with
MIN_MAX), batch dimension first.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
import torch.nn.functional as F  # noqa: N812
from torch import Tensor, nn


def mlp(in_dim: int, hidden_dims: Sequence[int], out_dim: int | None = None) -> nn.Sequential:
    """ReLU MLP `in_dim -> hidden_dims... -> out_dim` (no activation after the last layer).

    With `out_dim=None` the MLP ends with the last hidden layer's activation (a feature trunk).
    """
    layers: list[nn.Module] = []
    d = in_dim
    for h in hidden_dims:
        layers += [nn.Linear(d, h), nn.ReLU()]
        d = h
    if out_dim is not None:
        layers.append(nn.Linear(d, out_dim))
    return nn.Sequential(*layers)


def mlp_out_dim(in_dim: int, hidden_dims: Sequence[int]) -> int:
    """Width of the features an `mlp(in_dim, hidden_dims)` trunk produces."""
    return hidden_dims[-1] if len(hidden_dims) else in_dim


class StateValue(nn.Module):
    """A state-value head V(z) over an observation embedding: z [B, Z] -> [B] (IQL's V_psi)."""

    def __init__(self, in_dim: int, hidden_dims: Sequence[int]) -> None:
        super().__init__()
        self.net = mlp(in_dim, hidden_dims, 1)

    def forward(self, z: Tensor) -> Tensor:
        return self.net(z)[..., 0]


# --------------------------------------------------------------------------------------------------------
# Critic ensemble
# --------------------------------------------------------------------------------------------------------


class EnsembleLinear(nn.Module):
    """Weights and biases of E independent linear layers, x [E, N, in] -> [E, N, out] = x @ W + b.

    `EnsembleMLP` applies them, all members in one batched matmul (`torch.baddbmm`) per layer.
    """

    def __init__(self, ensemble_size: int, in_dim: int, out_dim: int) -> None:
        super().__init__()
        self.weight = nn.Parameter(torch.empty(ensemble_size, in_dim, out_dim))
        self.bias = nn.Parameter(torch.empty(ensemble_size, 1, out_dim))
        # Same initialisation as nn.Linear, member by member: U(-1/sqrt(in), 1/sqrt(in)).
        bound = 1.0 / math.sqrt(in_dim)
        nn.init.uniform_(self.weight, -bound, bound)
        nn.init.uniform_(self.bias, -bound, bound)


class _EnsembleMLPFunction(torch.autograd.Function):
    """Forward and backward of an ensemble ReLU MLP, activations and their gradients in place.

    Autograd's generic graph allocates a fresh tensor for every ReLU and every ReLU gradient. At the
    critics' sizes ([E, B * K, 512] floats, tens of MB on the CPU) writing into fresh memory costs about
    three times an in-place pass, and those passes were a quarter of a CQL update. ReLU's derivative is
    read from its output (h > 0), so nothing else needs to be kept. Gradients are computed only for the
    inputs that ask for them (no weight gradients when the weights are detached, no input gradient at the
    first layer when the input is data).

    The input is x [E, N, in], or, with `pairs` [B * K, A], the pairs [x_b, a_bk] of each of B states
    x [E, B, Z] with its K actions. Those pairs are never built: the first layer is split as
    x_b W_z + a_bk W_a, so the state part is computed once per state instead of once per action (for an
    RNN critic's 256-D state and CQL's 31 actions per state, most of the critics' arithmetic).
    """

    @staticmethod
    def forward(ctx, x: Tensor, pairs: Tensor | None, *params: Tensor) -> Tensor:
        n = len(params) // 2
        weights, biases = params[:n], params[n:]
        e, b, x_dim = x.shape
        h = torch.baddbmm(biases[0], x, weights[0][:, :x_dim])
        if pairs is not None:
            k = pairs.shape[0] // b
            h = torch.matmul(pairs, weights[0][:, x_dim:]).view(e, b, k, -1).add_(h.unsqueeze(2))
            h = h.view(e, b * k, -1)
        hidden = []  # the inputs of layers 1..n-1 (ReLU outputs)
        for w, bias in zip(weights[1:], biases[1:], strict=True):
            hidden.append(h.relu_())
            h = torch.baddbmm(bias, h, w)
        ctx.save_for_backward(x, pairs, *hidden, *weights)
        # Under autocast (lerobot-train --policy.use_amp=true) the backward must cast as the forward did.
        device = x.device.type
        ctx.autocast = (device, torch.is_autocast_enabled(device), torch.get_autocast_dtype(device))
        return h

    @staticmethod
    def backward(ctx, grad: Tensor) -> tuple[Tensor | None, ...]:
        device, enabled, dtype = ctx.autocast
        with torch.autocast(device, dtype=dtype, enabled=enabled):
            return _EnsembleMLPFunction._backward(ctx, grad)

    @staticmethod
    def _backward(ctx, grad: Tensor) -> tuple[Tensor | None, ...]:
        x, pairs, *saved = ctx.saved_tensors
        n = (len(saved) + 1) // 2
        hidden, weights = saved[: n - 1], saved[n - 1 :]
        needs_x, needs_pairs = ctx.needs_input_grad[:2]
        needs_w, needs_b = ctx.needs_input_grad[2 : 2 + n], ctx.needs_input_grad[2 + n :]
        grad_w: list[Tensor | None] = [None] * n
        grad_b: list[Tensor | None] = [None] * n
        g = grad  # gradient w.r.t. layer i's pre-activation output
        for i in reversed(range(1, n)):
            if needs_w[i]:
                grad_w[i] = torch.bmm(hidden[i - 1].transpose(1, 2), g)
            if needs_b[i]:
                grad_b[i] = g.sum(1, keepdim=True)
            g = torch.bmm(g, weights[i].transpose(1, 2))
            # through the ReLU that produced hidden[i - 1], in place on the fresh bmm output
            torch.ops.aten.threshold_backward.grad_input(g, hidden[i - 1], 0, grad_input=g)
        e, b, x_dim = x.shape
        w_x, w_pairs = weights[0][:, :x_dim], weights[0][:, x_dim:]
        grad_pairs = grad_w_pairs = None
        if pairs is not None:
            if needs_pairs:  # the actions are shared by the members: their gradients add up
                grad_pairs = torch.matmul(g, w_pairs.transpose(1, 2)).sum(0)
            if needs_w[0]:
                grad_w_pairs = torch.matmul(pairs.t(), g)
            g = g.view(e, b, -1, g.shape[-1]).sum(2)  # each state's part reached all of its K pairs
        if needs_w[0]:
            grad_w[0] = torch.bmm(x.transpose(1, 2), g)
            if grad_w_pairs is not None:
                grad_w[0] = torch.cat([grad_w[0], grad_w_pairs], dim=1)
        if needs_b[0]:
            grad_b[0] = g.sum(1, keepdim=True)
        grad_x = torch.bmm(g, w_x.transpose(1, 2)) if needs_x else None
        return (grad_x, grad_pairs, *grad_w, *grad_b)


class EnsembleMLP(nn.Module):
    """E ReLU MLPs with identical shapes, evaluated together (one `baddbmm` per layer)."""

    def __init__(self, ensemble_size: int, in_dim: int, hidden_dims: Sequence[int], out_dim: int) -> None:
        super().__init__()
        dims = [in_dim, *hidden_dims, out_dim]
        self.ensemble_size = ensemble_size
        self.layers = nn.ModuleList(
            EnsembleLinear(ensemble_size, a, b) for a, b in zip(dims[:-1], dims[1:], strict=True)
        )

    def forward(self, x: Tensor, pairs: Tensor | None = None, detach_params: bool = False) -> Tensor:
        """x: [E, N, in] (or [N, in], shared by all members) -> [E, N, out].

        With `pairs` [B * K, A] (K rows per state, state-major), x is B states [E, B, in - A] (or
        [B, in - A]) and the MLP reads the B * K inputs [x_b, pairs_bk]: -> [E, B * K, out].
        `detach_params=True` evaluates with the weights cut from the graph: gradients still flow to the
        inputs (e.g. to the actor's action) but never into the ensemble's own parameters.
        """
        if torch._C._are_functorch_transforms_active():
            # Inside torch.func transforms (vmap over seeds, grad) the custom autograd.Function, which has
            # no vmap rule, cannot run: the same arithmetic in plain autograd ops instead.
            return self.plain_forward(x, pairs, detach_params)
        x, weights, biases = self._operands(x, detach_params)
        return _EnsembleMLPFunction.apply(x, pairs, *weights, *biases)

    def _operands(self, x: Tensor, detach_params: bool) -> tuple[Tensor, list[Tensor], list[Tensor]]:
        """x as [E, N, in] (a shared [N, in] expanded), and the layers' weights and biases, detached on
        request."""
        if x.dim() == 2:
            x = x.unsqueeze(0).expand(self.ensemble_size, -1, -1)
        weights = [layer.weight for layer in self.layers]
        biases = [layer.bias for layer in self.layers]
        if detach_params:
            weights, biases = [w.detach() for w in weights], [b.detach() for b in biases]
        return x, weights, biases

    def plain_forward(self, x: Tensor, pairs: Tensor | None = None, detach_params: bool = False) -> Tensor:
        """`forward`'s arithmetic (the first layer split, x_b W_z computed once per state) in plain autograd
        ops, which torch.func can transform: `forward` takes this path inside vmap / grad.

        Unlike `reference_forward` it never builds the B * K pairs [x_b, pairs_bk]: for an RNN critic's
        256-D state that would multiply the first layer's work by about 25.
        """
        x, weights, biases = self._operands(x, detach_params)
        e, b, x_dim = x.shape
        h = torch.baddbmm(biases[0], x, weights[0][:, :x_dim])
        if pairs is not None:
            k = pairs.shape[0] // b
            h = torch.matmul(pairs, weights[0][:, x_dim:]).view(e, b, k, -1) + h.unsqueeze(2)
            h = h.reshape(e, b * k, -1)
        for w, bias in zip(weights[1:], biases[1:], strict=True):
            h = torch.baddbmm(bias, F.relu(h), w)
        return h

    def reference_forward(
        self, x: Tensor, pairs: Tensor | None = None, detach_params: bool = False
    ) -> Tensor:
        """What `forward` computes, in autograd's own ops: the inputs [x_b, pairs_bk] built, then
        relu(... relu(x W_1 + b_1) ...) W_n + b_n for every member.

        `forward` is this function with a hand-written backward (`_EnsembleMLPFunction`), faster and
        lighter; this plain version is its definition, which the tests compare values and gradients with.
        """
        if x.dim() == 2:
            x = x.unsqueeze(0).expand(self.ensemble_size, -1, -1)
        if pairs is not None:
            e, b, _ = x.shape
            k = pairs.shape[0] // b
            states = x.unsqueeze(2).expand(-1, -1, k, -1)
            actions = pairs.view(b, k, -1).expand(e, -1, -1, -1)
            x = torch.cat([states, actions], dim=-1).reshape(e, b * k, -1)
        for i, layer in enumerate(self.layers):
            weight, bias = layer.weight, layer.bias
            if detach_params:
                weight, bias = weight.detach(), bias.detach()
            x = torch.baddbmm(bias, x, weight)
            if i < len(self.layers) - 1:
                x = F.relu(x)
        return x


class CriticEnsemble(nn.Module):
    """E action-value heads Q_i(z, a) over an observation embedding z, evaluated as one computation.

    z is [B, Z] (shared by the critics: plain observations, a stacked window, or one shared RNN's output) or
    [E, B, Z] (one embedding per critic, e.g. one RNN per critic). Actions are [B, A] (one per state) or
    [B, K, A] (K candidate actions per state: data, uniform, policy samples...), giving Q [E, B] or [E, B, K].
    """

    def __init__(self, ensemble_size: int, obs_dim: int, action_dim: int, hidden_dims: Sequence[int]) -> None:
        super().__init__()
        self.ensemble_size = ensemble_size
        self.net = EnsembleMLP(ensemble_size, obs_dim + action_dim, hidden_dims, 1)

    def forward(self, z: Tensor, actions: Tensor, detach_params: bool = False) -> Tensor:
        single = actions.dim() == 2
        if single:
            actions = actions.unsqueeze(1)
        b, k, a = actions.shape
        q = self.net(z, actions.reshape(b * k, a), detach_params).reshape(self.ensemble_size, b, k)
        return q[..., 0] if single else q


# --------------------------------------------------------------------------------------------------------
# Actors and behaviour-cloning heads
# --------------------------------------------------------------------------------------------------------


def tanh_log_det_jacobian(u: Tensor) -> Tensor:
    """sum_j log(1 - tanh(u_j)^2), computed stably as 2 (log 2 - u - softplus(-2u)) (SAC, appendix C)."""
    return (2.0 * (math.log(2.0) - u - F.softplus(-2.0 * u))).sum(-1)


class TanhGaussianActor(nn.Module):
    """pi(a|s) = tanh(N(mu(s), sigma(s))): robomimic's GaussianActorNetwork with `use_tanh=True`.

    sigma = init_std * exp(raw), clamped to `std_limits`, so a fresh actor (last layer initialised in
    +-init_last_fc_weight) starts near sigma = init_std; mu is clamped to `mean_limits` as in robomimic.
    """

    def __init__(
        self,
        in_dim: int,
        hidden_dims: Sequence[int],
        action_dim: int,
        init_std: float = 0.3,
        init_last_fc_weight: float | None = 1e-3,
        std_limits: tuple[float, float] = (0.007, 7.5),
        mean_limits: tuple[float, float] = (-9.0, 9.0),
    ) -> None:
        super().__init__()
        self.action_dim = action_dim
        self.net = mlp(in_dim, hidden_dims, 2 * action_dim)
        if init_last_fc_weight is not None:
            last = self.net[-1]
            nn.init.uniform_(last.weight, -init_last_fc_weight, init_last_fc_weight)
            nn.init.uniform_(last.bias, -init_last_fc_weight, init_last_fc_weight)
        self.log_init_std = math.log(init_std)
        self.std_limits = std_limits
        self.mean_limits = mean_limits

    def forward(self, obs: Tensor) -> tuple[Tensor, Tensor]:
        """Mean and std of the pre-tanh Gaussian, each [..., A]."""
        mean, raw = self.net(obs).chunk(2, dim=-1)
        mean = mean.clamp(*self.mean_limits)
        std = torch.exp(raw + self.log_init_std).clamp(*self.std_limits)
        return mean, std

    @staticmethod
    def sample(mean: Tensor, std: Tensor, num_samples: int | None = None) -> tuple[Tensor, Tensor]:
        """Reparameterised sample a = tanh(mu + sigma eps) and its log-probability.

        mean/std [B, A] -> actions [B, A], log_prob [B]; with `num_samples=N`: [B, N, A] and [B, N].
        """
        if num_samples is not None:
            mean, std = mean.unsqueeze(-2), std.unsqueeze(-2)
            eps = torch.randn(
                *mean.shape[:-2], num_samples, mean.shape[-1], device=mean.device, dtype=mean.dtype
            )
        else:
            eps = torch.randn_like(mean)
        u = mean + std * eps
        # log N(u; mu, sigma) summed over action dims, minus the tanh change of variables.
        log_prob = (-0.5 * eps.pow(2) - std.log() - 0.5 * math.log(2 * math.pi)).sum(-1)
        return torch.tanh(u), log_prob - tanh_log_det_jacobian(u)

    @staticmethod
    def log_prob(mean: Tensor, std: Tensor, actions: Tensor, eps: float = 1e-6) -> Tensor:
        """log pi(a|s) of given actions in (-1, 1) (used by `bc_start_steps`): [B, A] -> [B]."""
        u = torch.atanh(actions.clamp(-1.0 + eps, 1.0 - eps))
        normal = torch.distributions.Normal(mean, std)
        return normal.log_prob(u).sum(-1) - tanh_log_det_jacobian(u)

    def mode(self, obs: Tensor) -> Tensor:
        """Deterministic action for evaluation: tanh of the mean (robomimic's `low_noise_eval`)."""
        mean, _ = self(obs)
        return torch.tanh(mean)


class ActorCritic(nn.Module):
    """The tanh-Gaussian actor and the critic ensemble with frozen target copies that CQL and IQL share.

    `actor_encoder` maps the actor's input to features ([B, F]); `critic_encoder` maps the critics' input
    to an embedding ([B, Z], or [E, B, Z] with one encoder per critic). Both expose `out_dim`. `cfg` is a
    CQL or IQL config (its `actor_*` and `critic_*` fields).
    """

    def __init__(self, cfg: Any, actor_encoder: nn.Module, critic_encoder: nn.Module, action_dim: int):
        super().__init__()
        self.cfg = cfg
        self.action_dim = action_dim
        self.actor_encoder = actor_encoder
        self.actor = TanhGaussianActor(
            actor_encoder.out_dim,
            cfg.actor_layer_dims,
            action_dim,
            init_std=cfg.actor_init_std,
            init_last_fc_weight=cfg.actor_init_last_fc_weight,
            std_limits=tuple(cfg.actor_std_limits),
            mean_limits=tuple(cfg.actor_mean_limits),
        )
        self.critic_encoder = critic_encoder
        self.critic = CriticEnsemble(
            cfg.critic_ensemble_n, critic_encoder.out_dim, action_dim, cfg.critic_layer_dims
        )
        # Targets start as exact copies and only move by soft updates (never by the optimizer).
        self.critic_target_encoder = copy.deepcopy(critic_encoder).requires_grad_(False)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)


class ActionHead(nn.Module):
    """Behaviour-cloning output head over a feature vector (robomimic's BC heads).

    - "deterministic": a = W h, trained with the mean squared error (robomimic's L2 loss).
    - "gaussian": one diagonal Gaussian, trained by negative log-likelihood (a GMM with one mode).
    - "gmm": a mixture of `num_modes` diagonal Gaussians (robomimic's GMM: tanh on the means, softplus
      scales plus `min_std`), trained by negative log-likelihood.
    Evaluation is deterministic: the output, or the mean of the most probable mixture component.
    """

    KINDS = ("deterministic", "gaussian", "gmm")

    def __init__(
        self, in_dim: int, action_dim: int, kind: str = "gmm", num_modes: int = 5, min_std: float = 1e-4
    ):
        super().__init__()
        if kind not in self.KINDS:
            raise ValueError(f"Unknown action head {kind!r}; expected one of {self.KINDS}.")
        self.kind = kind
        self.action_dim = action_dim
        self.num_modes = 1 if kind == "gaussian" else num_modes
        self.min_std = min_std
        if kind == "deterministic":
            self.out = nn.Linear(in_dim, action_dim)
        else:
            m = self.num_modes
            self.out = nn.Linear(in_dim, m * (2 * action_dim + 1))

    def _mixture(self, h: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        m, a = self.num_modes, self.action_dim
        out = self.out(h)
        means, scales, logits = out.split([m * a, m * a, m], dim=-1)
        means = torch.tanh(means.unflatten(-1, (m, a)))
        scales = F.softplus(scales.unflatten(-1, (m, a))) + self.min_std
        return means, scales, logits

    def loss(self, h: Tensor, actions: Tensor) -> Tensor:
        """Per-sample loss [...]: MSE (deterministic) or -log p(a|h) (gaussian / gmm)."""
        if self.kind == "deterministic":
            return (self.out(h) - actions).pow(2).mean(-1)
        means, scales, logits = self._mixture(h)
        # log sum_m pi_m N(a; mu_m, sigma_m), components diagonal.
        comp = torch.distributions.Normal(means, scales).log_prob(actions.unsqueeze(-2)).sum(-1)
        return -torch.logsumexp(torch.log_softmax(logits, dim=-1) + comp, dim=-1)

    def act(self, h: Tensor) -> Tensor:
        if self.kind == "deterministic":
            return self.out(h).clamp(-1.0, 1.0)
        means, _, logits = self._mixture(h)
        best = logits.argmax(-1)
        return torch.gather(means, -2, best[..., None, None].expand(*best.shape, 1, self.action_dim)).squeeze(
            -2
        )


# --------------------------------------------------------------------------------------------------------
# History encoders: [B, T, D] windows -> [B, Z] embeddings
# --------------------------------------------------------------------------------------------------------


class IdentityEncoder(nn.Module):
    """The current observation only (plain CQL / BC): x [B, D] -> [B, D]."""

    def __init__(self, in_dim: int) -> None:
        super().__init__()
        self.out_dim = in_dim

    def forward(self, x: Tensor) -> Tensor:
        return x


class StackEncoder(nn.Module):
    """CQL-EXT: the last t observations concatenated, oldest first: [B, t, D] -> [B, t * D]."""

    def __init__(self, in_dim: int, sequence_length: int) -> None:
        super().__init__()
        self.out_dim = in_dim * sequence_length

    def forward(self, x: Tensor) -> Tensor:
        return x.flatten(-2)


class RNNEncoder(nn.Module):
    """A multi-layer LSTM or GRU over a window [B, T, D], returning the last output [B, H].

    `forward_sequence` also exposes every step's output and the recurrent state, for policies that carry
    the hidden state across calls at rollout (bc_rnn).
    """

    def __init__(self, in_dim: int, hidden_dim: int, num_layers: int, rnn_type: str = "lstm") -> None:
        super().__init__()
        cls = {"lstm": nn.LSTM, "gru": nn.GRU}.get(rnn_type)
        if cls is None:
            raise ValueError(f"Unknown rnn_type {rnn_type!r}; expected 'lstm' or 'gru'.")
        self.rnn = cls(in_dim, hidden_dim, num_layers=num_layers, batch_first=True)
        self.out_dim = hidden_dim

    def forward_sequence(self, x: Tensor, state=None) -> tuple[Tensor, object]:
        return self.rnn(x, state)

    def forward(self, x: Tensor) -> Tensor:
        out, _ = self.rnn(x)
        return out[:, -1]


class EnsembleRNNEncoder(nn.Module):
    """One RNN per critic (CQL-RNN with `shared_critic_rnn=False`): [B, T, D] -> [E, B, H].

    The E small RNNs run one after the other; the critic heads on top are still one batched computation.
    """

    def __init__(
        self, ensemble_size: int, in_dim: int, hidden_dim: int, num_layers: int, rnn_type: str
    ) -> None:
        super().__init__()
        self.members = nn.ModuleList(
            RNNEncoder(in_dim, hidden_dim, num_layers, rnn_type) for _ in range(ensemble_size)
        )
        self.out_dim = hidden_dim

    def forward(self, x: Tensor) -> Tensor:
        return torch.stack([m(x) for m in self.members])


# --------------------------------------------------------------------------------------------------------
# Cameras: frames [..., C, H, W] in [0, 1] -> feature vectors, encoded once per frame and encoder
# --------------------------------------------------------------------------------------------------------

VISION_TRUNKS = ("small", "resnet18")


def crop_size(height: int, width: int, fraction: float) -> tuple[int, int]:
    """The crop of `fraction` of each side (robomimic's 76x76 of 84x84 is fraction 0.9), at least 1 pixel."""
    return max(1, round(fraction * height)), max(1, round(fraction * width))


class CropRandomizer(nn.Module):
    """robomimic's `CropRandomizer` with one crop per image: in training a random window of `fraction` of
    each side, its own position for every image; in evaluation the centre window. [N, C, H, W] ->
    [N, C, h, w]. The shift it trains against is the augmentation of DrQ and robomimic's image policies."""

    def __init__(self, fraction: float) -> None:
        super().__init__()
        self.fraction = fraction

    def forward(self, x: Tensor) -> Tensor:
        n, _, height, width = x.shape
        h, w = crop_size(height, width, self.fraction)
        if (h, w) == (height, width):
            return x
        if not self.training:
            top, left = (height - h) // 2, (width - w) // 2
            return x[..., top : top + h, left : left + w]
        top = torch.randint(0, height - h + 1, (n, 1, 1), device=x.device)
        left = torch.randint(0, width - w + 1, (n, 1, 1), device=x.device)
        rows = top + torch.arange(h, device=x.device).view(1, h, 1)
        cols = left + torch.arange(w, device=x.device).view(1, 1, w)
        image = torch.arange(n, device=x.device).view(n, 1, 1)
        return x.permute(0, 2, 3, 1)[image, rows, cols].permute(0, 3, 1, 2)  # [N, h, w, C] -> [N, C, h, w]


class SpatialSoftmax(nn.Module):
    """robomimic's `SpatialSoftmax` (Levine et al. 2016, deep spatial autoencoders): K keypoints of a
    feature map [N, C, H, W] -> [N, 2K].

    A 1x1 convolution makes K maps; each is a softmax over the H x W positions, and its keypoint is the
    expected (x, y) position under it, coordinates in [-1, 1]. The output does not depend on H and W, so one
    core serves cameras of several sizes. Temperature 1, not learned (robomimic's default)."""

    def __init__(self, in_channels: int, num_keypoints: int) -> None:
        super().__init__()
        self.keypoints = nn.Conv2d(in_channels, num_keypoints, kernel_size=1)
        self.out_dim = 2 * num_keypoints

    def forward(self, x: Tensor) -> Tensor:
        maps = self.keypoints(x)
        n, k, height, width = maps.shape
        attention = torch.softmax(maps.reshape(n, k, height * width), dim=-1).view(n, k, height, width)
        xs = torch.linspace(-1.0, 1.0, width, device=x.device, dtype=attention.dtype)
        ys = torch.linspace(-1.0, 1.0, height, device=x.device, dtype=attention.dtype)
        expected_x = (attention.sum(2) * xs).sum(-1)  # marginal over rows, then E[x]
        expected_y = (attention.sum(3) * ys).sum(-1)
        return torch.stack([expected_x, expected_y], dim=-1).reshape(n, self.out_dim)


def small_conv_trunk(in_channels: int, channels: int = 32) -> nn.Sequential:
    """The CPU trunk: three padded 32-channel convolutions (5x5 stride 2, 3x3 stride 2, 3x3), ReLUs.

    About 10 M multiply-adds for a 76x76 crop, some 20 times fewer than ResNet-18's conv layers, and a
    19x19 map left for the keypoints (LeRobot's SAC encoder strides down to 3x3, too coarse for them);
    the padding lets it read images of any size, 8x8 included.
    """
    trunk = nn.Sequential(
        nn.Conv2d(in_channels, channels, kernel_size=5, stride=2, padding=2),
        nn.ReLU(),
        nn.Conv2d(channels, channels, kernel_size=3, stride=2, padding=1),
        nn.ReLU(),
        nn.Conv2d(channels, channels, kernel_size=3, stride=1, padding=1),
        nn.ReLU(),
    )
    trunk.out_channels = channels
    return trunk


def resnet18_trunk(in_channels: int) -> nn.Module:
    """robomimic's `ResNet18Conv`: torchvision's ResNet-18 without its pooling and classifier, from scratch
    (no weights are downloaded). Its state-dict keys are torchvision's, so a saved
    `torchvision.models.resnet18().state_dict()` loads into it (`load_trunk_weights`)."""
    from torchvision.models.resnet import BasicBlock, ResNet

    class ResNet18Trunk(ResNet):
        out_channels = 512

        def __init__(self) -> None:
            super().__init__(BasicBlock, [2, 2, 2, 2])
            if in_channels != 3:
                self.conv1 = nn.Conv2d(in_channels, 64, kernel_size=7, stride=2, padding=3, bias=False)
            del self.avgpool, self.fc

        def forward(self, x: Tensor) -> Tensor:
            x = self.maxpool(self.relu(self.bn1(self.conv1(x))))
            return self.layer4(self.layer3(self.layer2(self.layer1(x))))

    return ResNet18Trunk()


class PretrainedTrunkError(ValueError):
    """A pretrained trunk's state dict that cannot be read or does not fit the configured trunk."""


def load_trunk_weights(trunk: nn.Module, path: str | Path) -> None:
    """Load a locally saved state dict (`torch.save(module.state_dict(), path)`) into `trunk`.

    A torchvision ResNet's classifier (`fc.*`) is dropped; every other key must match the trunk exactly.
    """
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except (OSError, RuntimeError, ValueError) as e:
        raise PretrainedTrunkError(f"cannot read a state dict from {path}: {e}") from None
    if not isinstance(state, dict):
        raise PretrainedTrunkError(f"{path} holds a {type(state).__name__}, not a state dict")
    state = {k: v for k, v in state.items() if not k.startswith("fc.")}
    found = state_dict_mismatch(trunk, state)
    if found:
        raise PretrainedTrunkError(
            f"the state dict in {path} does not fit the {type(trunk).__name__} trunk ({found})"
        )
    trunk.load_state_dict(state)


def state_dict_mismatch(module: nn.Module, state: dict[str, Tensor]) -> str | None:
    """What keeps `state` from loading into `module` exactly (its missing, unexpected and other-shape keys,
    a few of each), or None if it fits."""
    own = module.state_dict()
    missing, unexpected = sorted(set(own) - set(state)), sorted(set(state) - set(own))
    wrong = [k for k in own if k in state and tuple(state[k].shape) != tuple(own[k].shape)]
    found = "; ".join(
        f"{what}: {', '.join(keys[:4])}{', ...' if len(keys) > 4 else ''}"
        for what, keys in (("missing", missing), ("unexpected", unexpected), ("other shape", wrong))
        if keys
    )
    return found or None


class VisualCore(nn.Module):
    """robomimic's `VisualCore`: crop -> conv trunk -> spatial-softmax keypoints -> linear, [N, C, H, W] ->
    [N, feature_dim]. `trunk` is "small" (`small_conv_trunk`) or "resnet18" (`resnet18_trunk`)."""

    def __init__(
        self,
        in_channels: int,
        trunk: str = "small",
        num_keypoints: int = 32,
        feature_dim: int = 64,
        crop_fraction: float = 0.9,
        pretrained_trunk: str | Path | None = None,
    ) -> None:
        super().__init__()
        if trunk not in VISION_TRUNKS:
            raise ValueError(f"Unknown vision trunk {trunk!r}; expected one of {VISION_TRUNKS}.")
        self.crop = CropRandomizer(crop_fraction)
        self.trunk = small_conv_trunk(in_channels) if trunk == "small" else resnet18_trunk(in_channels)
        if pretrained_trunk is not None:
            load_trunk_weights(self.trunk, pretrained_trunk)
        self.pool = SpatialSoftmax(self.trunk.out_channels, num_keypoints)
        self.projection = nn.Linear(self.pool.out_dim, feature_dim)
        self.out_dim = feature_dim

    def forward(self, x: Tensor) -> Tensor:
        return self.projection(self.pool(self.trunk(self.crop(x))))


class CameraEncoder(nn.Module):
    """Every camera of a batch of frames through one `VisualCore`: {key: [..., C, H, W]} -> [..., n * F],
    the cameras' features in the order of `camera_shapes`.

    The cameras share the core (LeRobot's diffusion policy's default; robomimic gives each its own), so
    all frames of all cameras of one size go through the trunk in one call; a camera's slot in the output
    tells the layers above which camera it is.
    """

    def __init__(self, camera_shapes: dict[str, Sequence[int]], core: VisualCore) -> None:
        super().__init__()
        self.keys = list(camera_shapes)
        self.core = core
        self.out_dim = len(self.keys) * core.out_dim
        self.frozen = False
        self.groups: dict[tuple[int, ...], list[str]] = {}
        for key, shape in camera_shapes.items():
            self.groups.setdefault(tuple(int(s) for s in shape), []).append(key)

    def freeze(self) -> CameraEncoder:
        """No gradient for its parameters and evaluation mode for good (the centre crop): `train()` on it,
        or on a module holding it, leaves it in evaluation mode. Its features of a frame are then fixed,
        which is what lets a trainer encode every frame once and keep the features."""
        self.requires_grad_(False)
        self.frozen = True
        return self.train(False)

    def train(self, mode: bool = True) -> CameraEncoder:
        return super().train(mode and not self.frozen)

    def camera_features(self, images: dict[str, Tensor]) -> dict[str, Tensor]:
        """{key: [..., C, H, W]} -> {key: [..., F]}, one core call per image size for the cameras given
        (all of them, or any subset of them)."""
        features: dict[str, Tensor] = {}
        for shape, keys in self.groups.items():
            keys = [k for k in keys if k in images]
            if not keys:
                continue
            leading = images[keys[0]].shape[:-3]
            out = self.core(torch.cat([images[k].reshape(-1, *shape) for k in keys]))
            features.update(
                (k, f.reshape(*leading, -1)) for k, f in zip(keys, out.chunk(len(keys)), strict=True)
            )
        return features

    def forward(self, images: dict[str, Tensor]) -> Tensor:
        features = self.camera_features(images)
        return torch.cat([features[k] for k in self.keys], dim=-1)


def encoded_camera_key(key: str) -> str:
    """The batch key of camera `key`'s cached features: `observation.images.scene` ->
    `observation.encoded.images.scene`. Under `observation.`, as LeRobot's processors keep only such keys
    (and a few others) of a batch, but not under `observation.images.`, whose 3-D tensors LeRobot's batch
    step would take for one unbatched image and give a batch axis ([B, W, F] windows are 3-D)."""
    return "observation.encoded." + key.removeprefix("observation.")


class CachedFeaturesError(ValueError):
    """Cached camera features offered to an encoder that is not frozen (they are only its output if it is)."""


@dataclass
class CameraFrames:
    """The camera images of one batch, {key: [B, W, C, H, W]} (a window of W frames) or {key: [B, C, H, W]}
    (one frame), and what each `CameraEncoder` already made of them.

    `encode` runs an encoder only on the frames it has not encoded yet, so the frames that the windows s and
    s' share are encoded once per encoder and batch (again only where a gradient is now asked for and the
    kept features were made without one).

    `features` instead of `images`: each camera's frames already encoded by a frozen encoder, {key:
    [B, W, F]} or {key: [B, F]} (the fast trainer's feature cache); `encode` then only picks the window
    positions, for a frozen encoder only.
    """

    images: dict[str, Tensor]
    encoded: dict[int, dict[int | None, Tensor]] = field(default_factory=dict)
    features: dict[str, Tensor] | None = None

    def encode(self, encoder: CameraEncoder, frames: int | range | None) -> Tensor:
        """Features of window positions `frames`: [B, F] for one position, [B, len, F] for a range; None:
        the images have no window axis."""
        if self.features is not None:
            if not encoder.frozen:
                raise CachedFeaturesError(
                    "cached camera features are the output of a frozen encoder; this one is trained"
                )
            picked = [
                self.features[k] if frames is None else self.features[k][:, frames] for k in encoder.keys
            ]
            return torch.cat(picked, dim=-1)
        done = self.encoded.setdefault(id(encoder), {})
        wanted = [frames] if frames is None or isinstance(frames, int) else list(frames)
        grad = torch.is_grad_enabled() and any(p.requires_grad for p in encoder.parameters())
        missing = [f for f in wanted if f not in done or (grad and not done[f].requires_grad)]
        if missing == [None]:
            done[None] = encoder(self.images)
        elif missing:
            out = encoder({k: v[:, missing] for k, v in self.images.items()})  # one call for all of them
            done.update(zip(missing, out.unbind(1), strict=True))
        if frames is None or isinstance(frames, int):
            return done[frames]
        return torch.stack([done[f] for f in wanted], dim=1)


@dataclass
class CameraObservation:
    """A policy input with cameras: per-frame vectors [B, T, D] (or [B, D]) beside the camera frames of window
    positions `frames`, not encoded yet. Indexed like the vector tensor it stands for (`obs[:, :-1]`,
    `obs[:, 0]`), so the policies slice windows the same way with and without cameras."""

    vectors: Tensor
    cameras: CameraFrames
    frames: int | range | None

    def __getitem__(self, key: tuple[slice, int | slice]) -> CameraObservation:
        everything, position = key
        if everything != slice(None) or self.frames is None or isinstance(self.frames, int):
            raise IndexError("a CameraObservation is indexed as [:, position] on its window axis")
        return CameraObservation(self.vectors[:, position], self.cameras, self.frames[position])

    def with_vectors(self, *extra: Tensor) -> CameraObservation:
        """The same frames with more per-frame inputs after the vectors (e.g. a_{k-1}, r_{k-1})."""
        return CameraObservation(torch.cat([self.vectors, *extra], dim=-1), self.cameras, self.frames)


def append_vectors(obs: Tensor | CameraObservation, *extra: Tensor) -> Tensor | CameraObservation:
    """`extra` per-frame inputs concatenated after the observation's vectors, with or without cameras."""
    if isinstance(obs, CameraObservation):
        return obs.with_vectors(*extra)
    return torch.cat([obs, *extra], dim=-1)


def frame_vectors(
    obs: Tensor | CameraObservation, cameras: CameraEncoder | None, detach: bool = False
) -> Tensor:
    """Each frame as one flat vector, [camera features, vectors] (only the vectors without cameras)."""
    if cameras is None or not isinstance(obs, CameraObservation):
        return obs
    features = obs.cameras.encode(cameras, obs.frames)
    return torch.cat([features.detach() if detach else features, obs.vectors], dim=-1)


class CameraHistoryEncoder(nn.Module):
    """A history encoder (`IdentityEncoder`, `StackEncoder`, `RNNEncoder`...) over frames that hold
    cameras: each frame becomes [camera features, vectors] (`frame_vectors`), then `history` reads them.

    `borrowed=True` uses a `CameraEncoder` that another network owns and trains (the critics', when actor
    and critics share one): it is not a submodule here, so its parameters sit in one optimizer group only,
    and its features reach this network detached, as in LeRobot's SAC and DrQ.
    """

    def __init__(self, cameras: CameraEncoder, history: nn.Module, borrowed: bool = False) -> None:
        super().__init__()
        if borrowed:
            self.__dict__["borrowed_cameras"] = cameras
        else:
            self.cameras = cameras
        self.borrowed = borrowed
        self.history = history
        self.out_dim = history.out_dim

    @property
    def camera_encoder(self) -> CameraEncoder:
        return self.__dict__["borrowed_cameras"] if self.borrowed else self.cameras

    def __deepcopy__(self, memo: dict) -> CameraHistoryEncoder:
        """A copy that borrows the same camera encoder (it is not this module's to copy) and copies the rest:
        the target critics and IQL's value function are copies of the critic's encoder."""
        if self.borrowed:
            memo[id(self.camera_encoder)] = self.camera_encoder
        copied = type(self).__new__(type(self))
        memo[id(self)] = copied
        copied.__dict__.update(copy.deepcopy(self.__dict__, memo))
        return copied

    def frame_vectors(self, obs: CameraObservation) -> Tensor:
        return frame_vectors(obs, self.camera_encoder, detach=self.borrowed)

    def forward(self, obs: CameraObservation) -> Tensor:
        return self.history(self.frame_vectors(obs))
