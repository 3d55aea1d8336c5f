"""The IQL objective (Kostrikov, Nair, Levine 2021, "Offline RL with Implicit Q-Learning"), written once
for iql, iql_ext and iql_rnn.

The three policy types differ only in what the actor, the critics and the value function read, exactly as
in the CQL family; they hand `IQLAgent.loss` the same `CQLBatch` of already-encoded inputs. No loss term
ever evaluates a critic at an action outside the data. Equation numbers are the paper's:

  (5) Value, expectile regression of the target critics' minimum:
        L_V = E_(s,a)~D[ L2_tau( min_i Q'_i(s, a) - V(s) ) ],   L2_tau(u) = |tau - 1(u < 0)| u^2
      (tau = `expectile`; tau > 0.5 weights the errors where Q' lies above V more, so V approaches an
      upper expectile of Q' over the data's actions: a maximum over in-distribution actions)
  (6) Critics, TD on V instead of on a next action:
        L_Q = sum_i E[ (r + (1 - d) gamma V(s') - Q_i(s, a))^2 ]     (masked where no target exists)
  (7) Actor, advantage-weighted regression on the data's actions:
        L_pi = -E_(s,a)~D[ min(exp(beta (min_i Q'_i(s, a) - V(s))), max_weight) log pi(a|s) ]
      (beta = `temperature`; weight 1, plain behaviour cloning, during `bc_start_steps`)

As in `cql_objective`, LeRobot optimises one scalar with one optimizer step, so the parts are summed and
each part's gradient stays inside its own networks: V(s') and the target critics are evaluated without
gradients, the advantage reads a detached V(s). The three parts use the parameters before the step (CORL
and d3rlpy update V first and then Q with the V(s') computed before V's step: the same values).

Compared with the reference implementations (CORL `algorithms/offline/iql.py`, d3rlpy
`algos/qlearning/iql.py`; defaults in `IQLConfig`): V(s') comes from V itself, not a target copy (both);
the critics' TD losses are summed over the ensemble (d3rlpy; CORL averages, i.e. halves the step); the
actor is this package's tanh-squashed Gaussian (robomimic's, the CQL actor) rather than their Gaussian
with a state-independent std, so IQL, Cal-QL and CQL differ here only in the objective.
"""

from __future__ import annotations

import copy
from typing import TYPE_CHECKING

import torch
from torch import Tensor, nn

from lerobot_histcql.cql_objective import CQLBatch, bellman_target, masked_mean
from lerobot_histcql.networks import ActorCritic, StateValue, TanhGaussianActor

if TYPE_CHECKING:
    from lerobot_histcql.policies.iql.configuration_iql import IQLConfig


def expectile_loss(diff: Tensor, expectile: float) -> Tensor:
    """(5) The asymmetric squared loss E[ |tau - 1(u < 0)| u^2 ] of u = target - prediction."""
    weight = torch.where(diff < 0, 1.0 - expectile, expectile)
    return (weight * diff.pow(2)).mean()


def advantage_weights(advantage: Tensor, temperature: float, max_weight: float) -> Tensor:
    """(7) The AWR weights exp(beta * A), clipped at `max_weight` (the paper's 100) against overflow."""
    return torch.exp(temperature * advantage).clamp(max=max_weight)


class IQLAgent(ActorCritic):
    """`ActorCritic` (actor, critic ensemble, targets) plus the state-value function of one IQL learner.

    `actor_encoder` maps the actor's input to features ([B, F]), `critic_encoder` the critics' input to an
    embedding ([B, Z]); the value function reads its own copy of the critic encoder (a separate network,
    as in the paper: for a recurrent critic, V has its own RNN). Both encoders expose `out_dim`.
    """

    def __init__(
        self, cfg: IQLConfig, actor_encoder: nn.Module, critic_encoder: nn.Module, action_dim: int
    ) -> None:
        super().__init__(cfg, actor_encoder, critic_encoder, action_dim)
        self.value_encoder = copy.deepcopy(critic_encoder)
        self.value = StateValue(critic_encoder.out_dim, cfg.value_layer_dims)
        # Counts optimizer updates on the device (no host sync), for `bc_start_steps`.
        self.register_buffer("num_updates", torch.zeros((), dtype=torch.long))

    # ---- optimisation interface ----------------------------------------------------------------------

    def param_groups(self) -> list[dict]:
        """Parameter groups with their own learning rates (LeRobot's `get_optim_params`)."""
        cfg = self.cfg
        groups = [
            ("actor", [*self.actor_encoder.parameters(), *self.actor.parameters()], cfg.actor_lr),
            ("critic", [*self.critic_encoder.parameters(), *self.critic.parameters()], cfg.critic_lr),
            ("value", [*self.value_encoder.parameters(), *self.value.parameters()], cfg.value_lr),
        ]
        return [{"name": name, "params": params, "lr": lr} for name, params, lr in groups if params]

    @torch.no_grad()
    def soft_update_targets(self) -> None:
        """theta' <- (1 - tau) theta' + tau theta for the target critics (CORL's / d3rlpy's `tau`)."""
        src = [*self.critic_encoder.parameters(), *self.critic.parameters()]
        tgt = [*self.critic_target_encoder.parameters(), *self.critic_target.parameters()]
        torch._foreach_lerp_(tgt, src, self.cfg.target_tau)
        self.num_updates += 1

    # ---- the loss ------------------------------------------------------------------------------------

    def loss(self, b: CQLBatch) -> tuple[Tensor, dict[str, Tensor]]:
        """The one scalar LeRobot optimises: the sum of the three parts of `loss_terms`."""
        terms, info = self.loss_terms(b)
        return terms["value"] + terms["critic"] + terms["actor"], info

    def loss_terms(self, b: CQLBatch) -> tuple[dict[str, Tensor], dict[str, Tensor]]:
        """The three losses (5), (6), (7), each of whose gradients reaches only its own networks."""
        cfg = self.cfg
        with torch.no_grad():
            q_target = self.critic_target(self.critic_target_encoder(b.critic_obs), b.action).min(0).values
            v_next = self.value(self.value_encoder(b.critic_next_obs))
            y = bellman_target(b.reward, b.done, v_next, cfg.discount)

        # (5) V towards the upper expectile of the target critics' values at the data's actions.
        v = self.value(self.value_encoder(b.critic_obs))  # [B]
        value_loss = expectile_loss(q_target - v, cfg.expectile)

        # (6) Each critic on r + gamma V(s'), summed over critics.
        q_data = self.critic(self.critic_encoder(b.critic_obs), b.action)  # [E, B]
        td_loss = masked_mean((q_data - y).pow(2), b.td_mask)  # [E]

        # (7) Advantage-weighted log-likelihood of the data's actions.
        advantage = q_target - v.detach()
        weight = advantage_weights(advantage, cfg.temperature, cfg.max_weight)
        if cfg.bc_start_steps > 0:
            use_bc = (self.num_updates < cfg.bc_start_steps).to(weight.dtype)
            weight = use_bc + (1.0 - use_bc) * weight
        mean, std = self.actor(self.actor_encoder(b.actor_obs))
        actor_loss = -(weight * TanhGaussianActor.log_prob(mean, std, b.action)).mean()

        terms = {"value": value_loss, "critic": td_loss.sum(), "actor": actor_loss}
        info = {
            "value_loss": value_loss.detach(),
            "td_loss": td_loss.mean().detach(),
            "actor_loss": actor_loss.detach(),
            "q_data": q_data.mean().detach(),
            "v_data": v.mean().detach(),
            "q_target": y.mean(),
            "advantage": advantage.mean(),
            "awr_weight": weight.mean(),
        }
        return terms, info

    # ---- acting --------------------------------------------------------------------------------------

    @torch.no_grad()
    def act(self, actor_obs: Tensor) -> Tensor:
        """Deterministic action in [-1, 1]: tanh of the actor's mean."""
        return self.actor.mode(self.actor_encoder(actor_obs))
