"""CQL(H) loss: against an independent computation, Bellman target, Lagrange weight, targets, isolation."""

from __future__ import annotations

import math

import pytest
import torch
from histcql_helpers import make_policy, window_batch
from torch.distributions import Independent, Normal, TanhTransform, TransformedDistribution

from lerobot_histcql.cql_objective import bellman_target


def _warm_up(policy, steps: int = 3, seed: int = 1) -> None:
    """A few real updates so that online and target critics, alpha and w all differ from their init."""
    opt = torch.optim.Adam(policy.get_optim_params())
    for i in range(steps):
        loss, _ = policy.forward(window_batch(policy.config, seed=seed + i))
        opt.zero_grad()
        loss.backward()
        opt.step()
        policy.update()


def _reference_terms(agent, b, seed: int) -> dict[str, torch.Tensor]:
    """CQL(H) written out independently: per-critic loops, plain matmuls, torch.distributions log-probs.

    It draws its random numbers in the same order as `CQLAgent.loss_terms` (policy sample at s, backup
    samples at s', uniform actions, N samples at s, N samples at s') so both see the same actions.
    """
    torch.manual_seed(seed)
    cfg = agent.cfg
    bsz, a_dim = b.action.shape
    n, k, e = cfg.num_random_actions, cfg.num_action_samples, cfg.critic_ensemble_n

    def stats(x):
        mean, raw = agent.actor.net(x).chunk(2, dim=-1)
        std = torch.exp(raw + math.log(cfg.actor_init_std)).clamp(*cfg.actor_std_limits)
        return mean.clamp(*cfg.actor_mean_limits), std

    def draw(mean, std, shape):
        u = mean + std * torch.randn(*shape)
        a = torch.tanh(u)
        dist = TransformedDistribution(Independent(Normal(mean, std), 1), [TanhTransform()])
        return a, dist.log_prob(a)

    def q(critic, i, s, a):
        x = torch.cat([s.expand(*a.shape[:-1], s.shape[-1]), a], dim=-1)
        for j, layer in enumerate(critic.net.layers):
            x = x @ layer.weight[i] + layer.bias[i, 0]
            x = torch.relu(x) if j < len(critic.net.layers) - 1 else x
        return x[..., 0]

    s, s2, a_data = b.critic_obs, b.critic_next_obs, b.action
    mean, std = stats(s)
    a_pi, logp_pi = draw(mean, std, (bsz, a_dim))
    mean2, std2 = stats(s2)
    with torch.no_grad():
        m2, sd2 = mean2.unsqueeze(1).expand(-1, k, -1), std2.unsqueeze(1).expand(-1, k, -1)
        if cfg.backup_action == "mean":  # no draw: the RNG order is the same without it
            a_backup = torch.tanh(mean2).unsqueeze(1)
        else:
            a_backup, _ = draw(m2, sd2, (bsz, k, a_dim))
        q_next = torch.stack(
            [q(agent.critic_target, i, s2.unsqueeze(1), a_backup).max(-1).values for i in range(e)]
        )
        y = b.reward + (1 - b.done) * cfg.discount * q_next.min(0).values
        a_rand = torch.empty(bsz, n, a_dim).uniform_(-1, 1)
        mc, sc = mean.detach().unsqueeze(1).expand(-1, n, -1), std.detach().unsqueeze(1).expand(-1, n, -1)
        a_curr, logp_curr = draw(mc, sc, (bsz, n, a_dim))
        mn, sn = mean2.unsqueeze(1).expand(-1, n, -1), std2.unsqueeze(1).expand(-1, n, -1)
        a_next, logp_next = draw(mn, sn, (bsz, n, a_dim))

    alpha = agent.log_alpha.exp()
    w = agent.log_cql_weight.exp()
    critic_loss, gaps = 0.0, []
    for i in range(e):
        q_data = q(agent.critic, i, s, a_data)
        td = ((q_data - y) ** 2 * b.td_mask).sum() / b.td_mask.sum()
        cat = torch.cat(
            [
                q(agent.critic, i, s.unsqueeze(1), a_rand) - a_dim * math.log(0.5),
                q(agent.critic, i, s.unsqueeze(1), a_next) - logp_next,
                q(agent.critic, i, s.unsqueeze(1), a_curr) - logp_curr,
            ],
            dim=1,
        )
        gap = torch.logsumexp(cat, dim=1).mean() - q_data.mean()
        gaps.append(gap)
        critic_loss = critic_loss + td + w.detach() * (cfg.min_q_weight * gap - cfg.target_q_gap)
    q_pi = torch.stack([q(agent.critic, i, s, a_pi) for i in range(e)]).min(0).values
    return {
        "actor": (alpha.detach() * logp_pi - q_pi).mean(),
        "critic": critic_loss,
        "cql_weight": -(w * (cfg.min_q_weight * torch.stack(gaps).detach() - cfg.target_q_gap)).mean(),
        "entropy": -(agent.log_alpha * (logp_pi.detach() - a_dim)).mean(),
    }


@pytest.mark.parametrize(
    "backup", [{"num_action_samples": 2}, {"backup_action": "mean"}], ids=["sampled-backup", "mean-backup"]
)
def test_cql_loss_matches_independent_computation(backup):
    torch.manual_seed(0)
    policy = make_policy("cql", target_tau=0.3, **backup)
    _warm_up(policy)
    batch = window_batch(policy.config, batch_size=6, seed=42)
    batch["next.done"][1] = True
    batch["next.truncated"][2] = True
    batch["observation.state_is_pad"][2, 1] = True
    b = policy._transitions(batch)
    assert b.td_mask.tolist() == [1, 1, 0, 1, 1, 1]

    torch.manual_seed(7)
    terms, _ = policy.agent.loss_terms(b)
    ref = _reference_terms(policy.agent, b, seed=7)
    for name in ("actor", "critic", "cql_weight", "entropy"):
        torch.testing.assert_close(terms[name], ref[name], rtol=1e-4, atol=1e-5, msg=name)
    # The total is a real, non-trivial number (not all parts vanishing).
    assert abs(terms["critic"].item()) > 1e-3 and abs(terms["actor"].item()) > 1e-3


def test_mean_backup_needs_one_deterministic_action():
    with pytest.raises(ValueError, match="num_action_samples=1"):
        make_policy("cql", backup_action="mean", num_action_samples=4)
    with pytest.raises(ValueError, match="deterministic_backup=true"):
        make_policy("cql", backup_action="mean", deterministic_backup=False)
    with pytest.raises(ValueError, match="backup_action must be one of"):
        make_policy("cql", backup_action="max")


def test_bellman_target_done_and_values():
    r = torch.tensor([1.0, -1.0, 0.5])
    done = torch.tensor([0.0, 1.0, 0.0])
    q_next = torch.tensor([10.0, 10.0, -2.0])
    torch.testing.assert_close(bellman_target(r, done, q_next, 0.9), torch.tensor([10.0, -1.0, -1.3]))


def _loss_with(policy, batch, seed=3):
    """The TD part of the critic loss (s' also enters the CQL term through the pi(.|s') samples)."""
    torch.manual_seed(seed)
    _, info = policy.agent.loss_terms(policy._transitions(batch))
    return info["td_loss"]


def test_no_bootstrap_after_done_and_no_td_target_at_truncation():
    torch.manual_seed(0)
    policy = make_policy("cql")
    base = window_batch(policy.config, batch_size=4, seed=5)
    base["next.done"][0] = True
    base["next.truncated"][1] = True
    base["observation.state_is_pad"][1, 1] = True
    # The last frame of an episode without done or truncated flag: s' is padding, so no target either.
    base["observation.state_is_pad"][2, 1] = True
    ref = _loss_with(policy, base)

    # After done, s' must not matter (nothing bootstrapped) ...
    b = {k: v.clone() for k, v in base.items()}
    b["observation.state"][0, 1] += 5.0
    torch.testing.assert_close(_loss_with(policy, b), ref)
    # ... but the reward does (the target is r).
    b = {k: v.clone() for k, v in base.items()}
    b["next.reward"][0] += 3.0
    assert not torch.allclose(_loss_with(policy, b), ref)
    # A truncated last frame (and a padded s' without done) has no TD target: its reward does not matter.
    for i in (1, 2):
        b = {k: v.clone() for k, v in base.items()}
        b["next.reward"][i] += 3.0
        torch.testing.assert_close(_loss_with(policy, b), ref)
    # An ordinary transition's s' does matter.
    b = {k: v.clone() for k, v in base.items()}
    b["observation.state"][3, 1] += 5.0
    assert not torch.allclose(_loss_with(policy, b), ref)


@pytest.mark.parametrize("target_q_gap, direction", [(0.0, +1), (1e4, -1)])
def test_lagrange_weight_moves_towards_target_gap(target_q_gap, direction):
    torch.manual_seed(0)
    policy = make_policy("cql", target_q_gap=target_q_gap)
    batch = window_batch(policy.config, seed=2)
    _, info = policy.forward(batch)
    # Untrained critics: the log-sum-exp includes the uniform density term, so the gap is clearly positive.
    assert info["cql_gap"] > 1.0
    before = policy.agent.log_cql_weight.item()
    opt = torch.optim.Adam(policy.get_optim_params())
    loss, _ = policy.forward(batch)
    loss.backward()
    opt.step()
    after = policy.agent.log_cql_weight.item()
    # gap > target -> w grows (penalise harder); gap < target -> w shrinks.
    assert (after - before) * direction > 0


def test_fixed_cql_weight_without_target_gap():
    policy = make_policy("cql", target_q_gap=None, cql_weight=2.5)
    assert not policy.agent.automatic_cql_tuning
    assert all(g["name"] != "cql_weight" for g in policy.get_optim_params())
    _, info = policy.forward(window_batch(policy.config))
    assert info["cql_weight"] == pytest.approx(2.5)


def test_soft_target_update():
    torch.manual_seed(0)
    tau = 0.25
    policy = make_policy("cql", target_tau=tau)
    agent = policy.agent
    for p, t in zip(agent.critic.parameters(), agent.critic_target.parameters(), strict=True):
        torch.testing.assert_close(p, t)  # targets start as copies
    opt = torch.optim.Adam(policy.get_optim_params(), lr=1e-2)
    loss, _ = policy.forward(window_batch(policy.config))
    loss.backward()
    old_targets = [t.clone() for t in agent.critic_target.parameters()]
    opt.step()
    # The optimizer alone never touches the targets.
    for t, old in zip(agent.critic_target.parameters(), old_targets, strict=True):
        torch.testing.assert_close(t, old)
    policy.update()
    for p, t, old in zip(
        agent.critic.parameters(), agent.critic_target.parameters(), old_targets, strict=True
    ):
        torch.testing.assert_close(t, (1 - tau) * old + tau * p)
        assert not torch.allclose(t, old)
    assert int(agent.num_updates) == 1


def _grads(module):
    return [p.grad.clone() if p.grad is not None else torch.zeros_like(p) for p in module.parameters()]


def _nonzero(grads):
    return any(g.abs().sum() > 0 for g in grads)


@pytest.mark.parametrize(
    "policy_type, overrides",
    [
        ("cql", {}),
        ("cql_ext", {}),
        ("cql_rnn", {}),
        ("cql_rnn", {"shared_critic_rnn": False, "recurrent_actor": True, "critic_rnn_type": "gru"}),
    ],
)
def test_gradient_isolation(policy_type, overrides):
    torch.manual_seed(0)
    policy = make_policy(policy_type, **overrides)
    agent = policy.agent
    batch = window_batch(policy.config, seed=11)
    actor_nets = torch.nn.ModuleList([agent.actor, agent.actor_encoder])
    critic_nets = torch.nn.ModuleList([agent.critic, agent.critic_encoder])

    def grads_of(part):
        policy.zero_grad(set_to_none=True)
        torch.manual_seed(5)
        terms, _ = agent.loss_terms(policy._transitions(batch))
        terms[part].backward()
        return {
            "actor": _grads(actor_nets),
            "critic": _grads(critic_nets),
            "alpha": [agent.log_alpha.grad if agent.log_alpha.grad is not None else torch.zeros(())],
            "w": [agent.log_cql_weight.grad if agent.log_cql_weight.grad is not None else torch.zeros(())],
        }

    own = {"actor": "actor", "critic": "critic", "entropy": "alpha", "cql_weight": "w"}
    per_part = {part: grads_of(part) for part in own}
    for part, g in per_part.items():
        for net, grads in g.items():
            assert _nonzero(grads) == (net == own[part]), f"{part} loss -> {net} gradients"

    # The one scalar of `forward`: every network's gradient equals that of its own part alone.
    policy.zero_grad(set_to_none=True)
    torch.manual_seed(5)
    loss, _ = agent.loss(policy._transitions(batch))
    loss.backward()
    for a, b in zip(_grads(actor_nets), per_part["actor"]["actor"], strict=True):
        torch.testing.assert_close(a, b)
    for a, b in zip(_grads(critic_nets), per_part["critic"]["critic"], strict=True):
        torch.testing.assert_close(a, b)

    # A step on the actor loss alone leaves the critics (and their targets) unchanged, and the reverse.
    for part, frozen in (("actor", critic_nets), ("critic", actor_nets)):
        before = [p.clone() for p in frozen.parameters()]
        opt = torch.optim.Adam(policy.get_optim_params(), lr=1e-2)
        opt.zero_grad()
        torch.manual_seed(5)
        terms, _ = agent.loss_terms(policy._transitions(batch))
        terms[part].backward()
        opt.step()
        for p, old in zip(frozen.parameters(), before, strict=True):
            torch.testing.assert_close(p, old)


def test_param_groups_have_their_own_learning_rates():
    policy = make_policy("cql", actor_lr=1e-3, critic_lr=2e-4)
    groups = {g["name"]: g for g in policy.get_optim_params()}
    assert groups["actor"]["lr"] == 1e-3 and groups["entropy"]["lr"] == 1e-3
    assert groups["critic"]["lr"] == 2e-4 and groups["cql_weight"]["lr"] == 2e-4
    in_groups = {id(p) for g in groups.values() for p in g["params"]}
    trainable = {id(p) for p in policy.parameters() if p.requires_grad}
    assert in_groups == trainable  # every trainable parameter exactly once; targets excluded
    assert not any(id(p) in in_groups for p in policy.agent.critic_target.parameters())


def test_bc_start_steps_switches_the_actor_objective():
    torch.manual_seed(0)
    policy = make_policy("cql", bc_start_steps=1)
    batch = window_batch(policy.config, seed=4)
    torch.manual_seed(1)
    bc_terms, _ = policy.agent.loss_terms(policy._transitions(batch))
    policy.update()  # one update done: from now on the actor maximises Q
    torch.manual_seed(1)
    q_terms, _ = policy.agent.loss_terms(policy._transitions(batch))
    assert not torch.allclose(bc_terms["actor"], q_terms["actor"])
    torch.testing.assert_close(bc_terms["critic"], q_terms["critic"])
