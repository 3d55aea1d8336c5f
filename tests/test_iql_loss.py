"""IQL loss: against an independent computation, the expectile's asymmetry, the AWR clip, isolation."""

from __future__ import annotations

import pytest
import torch
from histcql_helpers import make_policy, window_batch
from torch.distributions import Independent, Normal, TanhTransform, TransformedDistribution

from lerobot_histcql.iql_objective import advantage_weights, expectile_loss


def _warm_up(policy, steps: int = 3) -> None:
    """A few real updates, so that the critics, their targets and V all differ from their init."""
    opt = torch.optim.Adam(policy.get_optim_params(), lr=1e-2)
    for i in range(steps):
        loss, _ = policy.forward(window_batch(policy.config, seed=10 + i))
        opt.zero_grad()
        loss.backward()
        opt.step()
        policy.update()


def _linear_stack(layers, x):
    """An nn.Sequential of Linear / ReLU written out as plain matmuls."""
    for layer in layers:
        x = torch.relu(x) if isinstance(layer, torch.nn.ReLU) else x @ layer.weight.T + layer.bias
    return x


def _q(critic, i, s, a):
    x = torch.cat([s, a], dim=-1)
    for j, layer in enumerate(critic.net.layers):
        x = x @ layer.weight[i] + layer.bias[i, 0]
        x = torch.relu(x) if j < len(critic.net.layers) - 1 else x
    return x[..., 0]


def _reference_terms(agent, b) -> dict[str, torch.Tensor]:
    """IQL's eqs. (5)-(7) written out: per-critic loops, an elementwise expectile weight, and the actor's
    log-likelihood from torch.distributions' tanh-transformed Gaussian."""
    cfg = agent.cfg
    # A stacked window is read flattened (oldest first); a single observation is already flat.
    s, s2, a = b.critic_obs.flatten(1), b.critic_next_obs.flatten(1), b.action
    e = cfg.critic_ensemble_n
    q_target = torch.stack([_q(agent.critic_target, i, s, a) for i in range(e)]).min(0).values
    v = _linear_stack(agent.value.net, s)[:, 0]
    v_next = _linear_stack(agent.value.net, s2)[:, 0].detach()
    y = b.reward + (1 - b.done) * cfg.discount * v_next

    u = q_target - v
    tau = torch.tensor([cfg.expectile if x >= 0 else 1 - cfg.expectile for x in u.tolist()])
    value = (tau * u**2).mean()

    critic = 0.0
    for i in range(e):
        td = (_q(agent.critic, i, s, a) - y) ** 2
        critic = critic + (td * b.td_mask).sum() / b.td_mask.sum()

    mean, raw = _linear_stack(agent.actor.net, b.actor_obs.flatten(1)).chunk(2, dim=-1)
    mean = mean.clamp(*cfg.actor_mean_limits)
    std = torch.exp(raw + torch.tensor(cfg.actor_init_std).log()).clamp(*cfg.actor_std_limits)
    dist = TransformedDistribution(Independent(Normal(mean, std), 1), [TanhTransform()])
    weight = torch.minimum(torch.exp(cfg.temperature * (q_target - v.detach())), torch.tensor(cfg.max_weight))
    actor = -(weight * dist.log_prob(a)).mean()
    return {"value": value, "critic": critic, "actor": actor}


@pytest.mark.parametrize("policy_type", ["iql", "iql_ext"])
def test_iql_loss_matches_independent_computation(policy_type):
    torch.manual_seed(0)
    policy = make_policy(policy_type, target_tau=0.3, temperature=1.0)
    _warm_up(policy)
    batch = window_batch(policy.config, batch_size=6, seed=42)
    batch["next.done"][1] = True
    batch["next.truncated"][2] = True
    batch["observation.state_is_pad"][2, -1] = True
    b = policy._transitions(batch)
    assert b.td_mask.tolist() == [1, 1, 0, 1, 1, 1] and b.done.tolist() == [0, 1, 0, 0, 0, 0]

    terms, info = policy.agent.loss_terms(b)
    ref = _reference_terms(policy.agent, b)
    for name in ("value", "critic", "actor"):
        torch.testing.assert_close(terms[name], ref[name], rtol=1e-4, atol=1e-5, msg=name)
        assert abs(terms[name].item()) > 1e-4, name  # every part is a real, non-trivial number
    # Gradients too: the same function of the same parameters.
    params = [p for p in policy.parameters() if p.requires_grad]
    ours = torch.autograd.grad(sum(terms.values()), params, allow_unused=True)
    theirs = torch.autograd.grad(sum(ref.values()), params, allow_unused=True)
    for g, h in zip(ours, theirs, strict=True):
        assert (g is None) == (h is None)
        if g is not None:
            torch.testing.assert_close(g, h, rtol=1e-4, atol=1e-6)


def test_expectile_loss_is_asymmetric():
    tau = 0.7
    # A target above the prediction costs tau, one below it 1 - tau (eq. 5's |tau - 1(u < 0)|).
    assert expectile_loss(torch.tensor([2.0]), tau).item() == pytest.approx(tau * 4)
    assert expectile_loss(torch.tensor([-2.0]), tau).item() == pytest.approx((1 - tau) * 4)
    assert expectile_loss(torch.tensor([2.0, -2.0]), 0.5).item() == pytest.approx(0.5 * 4)
    # Its minimiser over a constant V is the tau-expectile: for targets {0, 1} it solves
    # tau (1 - v) = (1 - tau) v, i.e. v = tau, above the mean 0.5 for tau > 0.5.
    targets = torch.tensor([0.0, 1.0])
    grid = torch.linspace(0, 1, 1001)
    losses = torch.stack([expectile_loss(targets - v, 0.9) for v in grid])
    assert grid[losses.argmin()].item() == pytest.approx(0.9, abs=1e-3)


def test_advantage_weights_are_clipped():
    adv = torch.tensor([-1.0, 0.0, 0.5, 10.0])
    w = advantage_weights(adv, temperature=3.0, max_weight=100.0)
    torch.testing.assert_close(w[:3], torch.exp(3.0 * adv[:3]))
    assert w[3].item() == 100.0  # exp(30) clipped


def test_bc_start_steps_give_every_data_action_weight_one():
    torch.manual_seed(0)
    policy = make_policy("iql", bc_start_steps=2, temperature=5.0)
    _warm_up(policy, steps=1)  # one update: still inside the warm start
    b = policy._transitions(window_batch(policy.config, seed=3))
    _, info = policy.agent.loss_terms(b)
    assert info["awr_weight"].item() == 1.0
    _warm_up(policy, steps=1)  # two updates: IQL's own weights from now on
    _, info = policy.agent.loss_terms(b)
    assert info["awr_weight"].item() != 1.0


def _grad_owners(policy, term: torch.Tensor) -> set[str]:
    """The top-level agent modules whose parameters receive a non-zero gradient from `term`."""
    named = [(n, p) for n, p in policy.agent.named_parameters() if p.requires_grad]
    grads = torch.autograd.grad(term, [p for _, p in named], allow_unused=True, retain_graph=True)
    return {
        n.split(".")[0] for (n, _), g in zip(named, grads, strict=True) if g is not None and g.abs().sum() > 0
    }


@pytest.mark.parametrize("policy_type, overrides", [("iql", {}), ("iql_rnn", {"recurrent_actor": True})])
def test_each_loss_moves_only_its_own_networks(policy_type, overrides):
    torch.manual_seed(0)
    policy = make_policy(policy_type, **overrides)
    _warm_up(policy, steps=1)
    terms, _ = policy.agent.loss_terms(policy._transitions(window_batch(policy.config, seed=5)))
    rnn = policy_type == "iql_rnn"
    assert _grad_owners(policy, terms["value"]) == {"value", *(["value_encoder"] if rnn else [])}
    assert _grad_owners(policy, terms["critic"]) == {"critic", *(["critic_encoder"] if rnn else [])}
    assert _grad_owners(policy, terms["actor"]) == {"actor", *(["actor_encoder"] if rnn else [])}
    # The value function has its own RNN (a copy of the critics' at init, a separate network after).
    if rnn:
        assert policy.agent.value_encoder is not policy.agent.critic_encoder


def test_param_groups_have_their_own_learning_rates():
    policy = make_policy("iql", actor_lr=1e-3, critic_lr=2e-3, value_lr=3e-3)
    groups = {g["name"]: g["lr"] for g in policy.get_optim_params()}
    assert groups == {"actor": 1e-3, "critic": 2e-3, "value": 3e-3}


def test_bad_iql_settings_fail_in_one_line():
    with pytest.raises(ValueError, match="expectile must be in"):
        make_policy("iql", expectile=1.0)
    with pytest.raises(ValueError, match="temperature must be >= 0"):
        make_policy("iql", temperature=-1.0)
    with pytest.raises(ValueError, match="shared_critic_rnn=true"):
        make_policy("iql_rnn", shared_critic_rnn=False)
