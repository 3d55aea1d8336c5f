"""The CQL(H) objective with robomimic's semantics, written once for cql, cql_ext and cql_rnn, and with the
Cal-QL floor (step 3') for calql, calql_ext and calql_rnn.

The three policy types of each family differ only in what the actor and the critics read (the current observation, a
stacked window, or an RNN over (o, a_prev, r_prev) steps). They hand `CQLAgent.loss` a `CQLBatch` of
already-encoded inputs. One method per loss term, in this order: `critic_loss` (steps 1-4),
`cql_weight_loss` (4), `actor_loss` (5), `temperature_loss` (6):

  1. Bellman target, deterministic backup:  y = r + (1 - d) * gamma * min_i Q'_i(s', a'),  a' ~ pi(.|s')
                                            (a' = tanh(mu(s')) with `backup_action="mean"`, as d3rlpy)
  2. TD error per critic:                   L_TD,i = E[(Q_i(s, a) - y)^2]   (masked where no target exists)
  3. CQL(H) gap per critic, importance-sampled log-sum-exp over N uniform, N pi(.|s) and N pi(.|s') actions:
       gap_i = E_s[ log sum_j exp(Q_i(s, a_j) - log mu(a_j|s)) ] - E_(s,a)~D[ Q_i(s, a) ]
  3'. Cal-QL (Nakamoto et al. 2023, eq. (5.1) and Algorithm 1), only when the batch has `mc_return`:
     the policy samples' values enter the log-sum-exp as max(Q_i(s, a_j), V_mu(s)), V_mu(s) the
     Monte-Carlo return of the data from s, so the critics are not pushed below the data's own return
     (the uniform samples and Q(s, a_data) are left as they are, as in CORL's and d3rlpy's Cal-QL)
  4. Lagrangian CQL weight:                 L_CQL,i = w * (min_q_weight * gap_i - target_q_gap),
                                            w = clamp(exp(log w), 0, 1e6) trained to maximise sum_i L_CQL,i
  5. Actor (SAC):                           L_pi = E[ alpha log pi(a~|s) - min_i Q_i(s, a~) ],  a~ ~ pi(.|s)
                                            (or - log pi(a_data|s) instead of Q during `bc_start_steps`)
  6. Temperature:                           L_alpha = -E[ log alpha * (log pi(a~|s) + target_entropy) ]

LeRobot's `lerobot-train` optimises ONE scalar with ONE optimizer step, so the parts are summed and each
part's gradient is kept inside its own networks: the actor loss sees the critics with detached weights
(and a detached observation embedding), the critic loss sees detached policy samples, the CQL weight and
the temperature see detached gaps / log-probabilities. Every network therefore receives exactly the
gradient of its own robomimic loss, evaluated at the parameters before the step (robomimic steps the actor
first and then computes the critic loss with the updated actor; here all parts use the same parameters).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import torch
import torch.nn.functional as F  # noqa: N812
from torch import Tensor, nn

from lerobot_histcql.networks import ActorCritic, TanhGaussianActor

if TYPE_CHECKING:
    from lerobot_histcql.policies.cql.configuration_cql import CQLConfig

CQL_WEIGHT_MAX = 1e6


@dataclass
class CQLBatch:
    """One batch of transitions, with observations already in the form the encoders read.

    actor_obs / actor_next_obs: the actor encoder's input at s and s'.
    critic_obs / critic_next_obs: the critic encoder's input at s and s'.
    action [B, A] in [-1, 1]; reward [B]; done [B] (1: the episode terminated after this transition, so
    nothing is bootstrapped); td_mask [B] (0: no TD target at all, e.g. the last frame of a truncated
    episode, whose s' is not in the data); mc_return [B] (Cal-QL only): the discounted Monte-Carlo
    return of the data from s to the end of its episode, the floor of step 3'; None for plain CQL.
    """

    actor_obs: Tensor
    actor_next_obs: Tensor
    critic_obs: Tensor
    critic_next_obs: Tensor
    action: Tensor
    reward: Tensor
    done: Tensor
    td_mask: Tensor
    mc_return: Tensor | None = None


def bellman_target(reward: Tensor, done: Tensor, next_q: Tensor, discount: float) -> Tensor:
    """y = r + (1 - d) * gamma * Q(s', a'): no bootstrapping past a terminal transition."""
    return reward + (1.0 - done) * discount * next_q


def masked_mean(x: Tensor, mask: Tensor) -> Tensor:
    """Mean of x over the last dimension where mask is 1 (0 if the mask is empty)."""
    return (x * mask).sum(-1) / mask.sum().clamp_min(1.0)


def cql_gap(
    q_data: Tensor,
    q_rand: Tensor,
    q_curr: Tensor,
    q_next: Tensor,
    log_prob_curr: Tensor,
    log_prob_next: Tensor,
    action_dim: int,
) -> Tensor:
    """CQL(H) gap per critic (step 3 above).

    q_data [E, B]; q_rand, q_curr, q_next [E, B, N]; log_prob_curr, log_prob_next [B, N] -> gap [E].
    Uniform actions on [-1, 1]^A have density 0.5^A; policy samples are divided by their own density.
    """
    log_uniform_density = action_dim * math.log(0.5)
    q_cat = torch.cat([q_rand - log_uniform_density, q_next - log_prob_next, q_curr - log_prob_curr], dim=-1)
    return torch.logsumexp(q_cat, dim=-1).mean(-1) - q_data.mean(-1)


def calibrated(q_curr: Tensor, q_next: Tensor, mc_return: Tensor) -> tuple[Tensor, Tensor, dict[str, Tensor]]:
    """(3') Cal-QL: the policy samples' values q_curr, q_next [E, B, N] floored at mc_return [B].

    Where Q_i(s, a_pi) lies below the floor, max() passes no gradient: the push-down stops there. Also
    returns `calql_floor_rate`, the fraction of those values the floor replaced (CORL's `bound_rate`).
    """
    floor = mc_return.reshape(1, -1, 1)
    rate = torch.cat([q_curr < floor, q_next < floor], dim=-1).float().mean().detach()
    return torch.maximum(q_curr, floor), torch.maximum(q_next, floor), {"calql_floor_rate": rate}


class CQLAgent(ActorCritic):
    """`ActorCritic` (actor, critic ensemble, targets) plus the temperature and CQL weight of one CQL learner."""

    def __init__(self, cfg: CQLConfig, actor_encoder: nn.Module, critic_encoder: nn.Module, action_dim: int):
        super().__init__(cfg, actor_encoder, critic_encoder, action_dim)
        self.automatic_entropy_tuning = cfg.automatic_entropy_tuning
        self.target_entropy = -float(action_dim) if cfg.target_entropy is None else float(cfg.target_entropy)
        log_alpha = torch.tensor(math.log(cfg.init_entropy_weight))
        if self.automatic_entropy_tuning:
            self.log_alpha = nn.Parameter(log_alpha)
        else:
            self.register_buffer("log_alpha", log_alpha)

        # robomimic: a non-negative target_q_gap turns the CQL weight into a Lagrange multiplier.
        self.automatic_cql_tuning = cfg.target_q_gap is not None and cfg.target_q_gap >= 0
        self.target_q_gap = float(cfg.target_q_gap) if self.automatic_cql_tuning else 0.0
        log_w = torch.tensor(0.0 if self.automatic_cql_tuning else math.log(cfg.cql_weight))
        if self.automatic_cql_tuning:
            self.log_cql_weight = nn.Parameter(log_w)
        else:
            self.register_buffer("log_cql_weight", log_w)
        # Counts optimizer updates on the device (no host sync), for `bc_start_steps`.
        self.register_buffer("num_updates", torch.zeros((), dtype=torch.long))

    # ---- optimisation interface ----------------------------------------------------------------------

    def param_groups(self) -> list[dict]:
        """Parameter groups with their own learning rates (LeRobot's `get_optim_params`)."""
        cfg = self.cfg
        groups = [
            {
                "name": "actor",
                "params": [*self.actor_encoder.parameters(), *self.actor.parameters()],
                "lr": cfg.actor_lr,
            },
            {
                "name": "critic",
                "params": [*self.critic_encoder.parameters(), *self.critic.parameters()],
                "lr": cfg.critic_lr,
            },
        ]
        if self.automatic_entropy_tuning:
            groups.append(
                {
                    "name": "entropy",
                    "params": [self.log_alpha],
                    "lr": cfg.entropy_lr if cfg.entropy_lr is not None else cfg.actor_lr,
                }
            )
        if self.automatic_cql_tuning:
            groups.append(
                {
                    "name": "cql_weight",
                    "params": [self.log_cql_weight],
                    "lr": cfg.cql_weight_lr if cfg.cql_weight_lr is not None else cfg.critic_lr,
                }
            )
        return [g for g in groups if g["params"]]

    @torch.no_grad()
    def soft_update_targets(self) -> None:
        """theta' <- (1 - tau) theta' + tau theta for the critic targets (robomimic's `target_tau`)."""
        src = [*self.critic_encoder.parameters(), *self.critic.parameters()]
        tgt = [*self.critic_target_encoder.parameters(), *self.critic_target.parameters()]
        if src:
            torch._foreach_lerp_(tgt, src, self.cfg.target_tau)
        self.num_updates += 1

    # ---- the loss ------------------------------------------------------------------------------------

    def loss(self, b: CQLBatch) -> tuple[Tensor, dict[str, Tensor]]:
        """The one scalar LeRobot optimises: the sum of the four parts of `loss_terms`."""
        terms, info = self.loss_terms(b)
        return terms["actor"] + terms["critic"] + terms["cql_weight"] + terms["entropy"], info

    def loss_terms(self, b: CQLBatch) -> tuple[dict[str, Tensor], dict[str, Tensor]]:
        """The four losses, each of whose gradients reaches only its own parameters, and logging info.

        The actor's output at s and the critics' embedding of s are computed once and shared: the actor
        loss reads them with gradients, the critic loss reads detached policy samples.
        """
        mean, std = self.actor(self.actor_encoder(b.actor_obs))
        pi_action, pi_log_prob = TanhGaussianActor.sample(mean, std)  # reparameterised: grads reach the actor
        z = self.critic_encoder(b.critic_obs)
        critic_loss, cql_term, info = self.critic_loss(b, z, mean.detach(), std.detach())
        actor_loss, q_pi = self.actor_loss(b, z.detach(), pi_action, pi_log_prob, mean, std)
        terms = {
            "actor": actor_loss,
            "critic": critic_loss,
            "cql_weight": self.cql_weight_loss(cql_term),
            "entropy": self.temperature_loss(pi_log_prob),
        }
        info |= {
            "q_policy": q_pi.mean().detach(),
            "actor_loss": actor_loss.detach(),
            "alpha": self.log_alpha.exp().detach(),
            "entropy": -pi_log_prob.mean().detach(),
        }
        return terms, info

    def critic_loss(
        self, b: CQLBatch, z: Tensor, mean: Tensor, std: Tensor
    ) -> tuple[Tensor, Tensor, dict[str, Tensor]]:
        """Steps (1)-(4) for the critics: TD error plus the weighted CQL(H) gap, summed over critics.

        `z` is the critics' embedding of s; `mean`, `std` the (detached) actor output at s. Returns the
        loss, the per-critic CQL term (for the weight's own loss) and logging info.
        """
        cfg = self.cfg
        n = cfg.num_random_actions
        sample = TanhGaussianActor.sample
        with torch.no_grad():
            next_mean, next_std = self.actor(self.actor_encoder(b.actor_next_obs))
            # (1) Bellman target with the target critics; robomimic takes the max over several backup
            # samples per critic (`num_action_samples` > 1), then the min over critics.
            if cfg.backup_action == "mean":
                backup_actions = torch.tanh(next_mean).unsqueeze(1)
            else:
                backup_actions, backup_log_prob = sample(next_mean, next_std, cfg.num_action_samples)
            q_next_target = self.critic_target(self.critic_target_encoder(b.critic_next_obs), backup_actions)
            q_next_target = q_next_target.max(-1).values.min(0).values
            if not cfg.deterministic_backup and cfg.num_action_samples == 1:
                q_next_target = q_next_target - self.log_alpha.exp() * backup_log_prob[:, 0]
            y = bellman_target(b.reward, b.done, q_next_target, cfg.discount)
            # CQL samples: uniform, pi(.|s) and pi(.|s'); their log-densities are constants for the critics.
            bsz, a_dim = b.action.shape
            rand_actions = b.action.new_empty(bsz, n, a_dim).uniform_(-1.0, 1.0)
            curr_actions, curr_log_prob = sample(mean, std, n)
            next_actions, next_log_prob = sample(next_mean, next_std, n)

        # The data action and the 3N CQL actions for every state, in one batched critic evaluation.
        candidates = torch.cat([b.action.unsqueeze(1), rand_actions, curr_actions, next_actions], dim=1)
        q_all = self.critic(z, candidates)  # [E, B, 1 + 3N]
        q_data = q_all[..., 0]
        q_rand, q_curr, q_next = q_all[..., 1:].split(n, dim=-1)
        calibration = {}
        if b.mc_return is not None:
            q_curr, q_next, calibration = calibrated(q_curr, q_next, b.mc_return)

        # (2) TD error, summed over critics (each critic gets the gradient of its own TD loss).
        td_err = (
            F.smooth_l1_loss(q_data, y.expand_as(q_data), reduction="none")
            if cfg.use_huber
            else (q_data - y).pow(2)
        )
        td_loss = masked_mean(td_err, b.td_mask)  # [E]

        # (3) CQL(H) gap per critic, weighted by the (detached) Lagrangian weight of (4).
        gap = cql_gap(q_data, q_rand, q_curr, q_next, curr_log_prob, next_log_prob, self.action_dim)
        cql_term = cfg.min_q_weight * gap - self.target_q_gap  # [E]
        loss = td_loss.sum() + (self.cql_weight.detach() * cql_term).sum()
        info = {
            "td_loss": td_loss.mean().detach(),
            "cql_gap": gap.mean().detach(),
            "q_data": q_data.mean().detach(),
            "q_target": y.mean(),
            "cql_weight": self.cql_weight.detach(),
        } | calibration
        return loss, cql_term.detach(), info

    def cql_weight_loss(self, cql_term: Tensor) -> Tensor:
        """(4) The Lagrange multiplier w rises while the gap exceeds `target_q_gap`: L_w = -w * term."""
        if not self.automatic_cql_tuning:
            return torch.zeros((), device=cql_term.device)
        return -(self.cql_weight * cql_term).mean()

    def actor_loss(
        self, b: CQLBatch, z: Tensor, pi_action: Tensor, pi_log_prob: Tensor, mean: Tensor, std: Tensor
    ) -> tuple[Tensor, Tensor]:
        """(5) SAC actor loss at a reparameterised sample a~ ~ pi(.|s); returns the loss and the Q used.

        `z` is the detached critic embedding and the critics' weights are detached, so only the actor
        moves. During `bc_start_steps` Q is replaced by log pi(a_data|s) (`mean`, `std`: the actor at s).
        """
        q_pi = self.critic(z, pi_action, detach_params=True).min(0).values  # [B]
        if self.cfg.bc_start_steps > 0:
            use_bc = (self.num_updates < self.cfg.bc_start_steps).to(q_pi.dtype)
            q_pi = use_bc * TanhGaussianActor.log_prob(mean, std, b.action) + (1.0 - use_bc) * q_pi
        return (self.log_alpha.exp().detach() * pi_log_prob - q_pi).mean(), q_pi

    def temperature_loss(self, pi_log_prob: Tensor) -> Tensor:
        """(6) alpha towards the target entropy: L_alpha = -E[log alpha * (log pi + target_entropy)]."""
        if not self.automatic_entropy_tuning:
            return torch.zeros((), device=pi_log_prob.device)
        return -(self.log_alpha * (pi_log_prob.detach() + self.target_entropy)).mean()

    @property
    def cql_weight(self) -> Tensor:
        """w = clamp(exp(log w), 0, 1e6)."""
        return self.log_cql_weight.exp().clamp(0.0, CQL_WEIGHT_MAX)

    # ---- acting --------------------------------------------------------------------------------------

    @torch.no_grad()
    def act(self, actor_obs: Tensor) -> Tensor:
        """Deterministic action in [-1, 1]: tanh of the actor's mean."""
        return self.actor.mode(self.actor_encoder(actor_obs))
