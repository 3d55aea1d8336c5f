"""Cal-QL: the floored CQL loss against an independent computation (floor binding and not), and the
Monte-Carlo returns it is floored at, computed once from a real dataset and looked up per frame."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from histcql_helpers import make_config, make_policy, make_synthetic_dataset, window_batch
from torch.distributions import Independent, Normal, TanhTransform, TransformedDistribution

from lerobot_histcql.data.in_memory import InMemoryWindowDataset
from lerobot_histcql.policies.calql.returns import MissingReturnsError, lookup, returns_to_go


def _q(critic, i, s, a):
    x = torch.cat([s.expand(*a.shape[:-1], s.shape[-1]), a], dim=-1)
    for j, layer in enumerate(critic.net.layers):
        x = x @ layer.weight[i] + layer.bias[i, 0]
        x = torch.relu(x) if j < len(critic.net.layers) - 1 else x
    return x[..., 0]


def _reference_critic_loss(agent, b, floor: torch.Tensor, seed: int) -> torch.Tensor:
    """The critics' loss of Cal-QL written out: per-critic loops, torch.distributions log-probs, and
    max(Q, V_mu) on the N samples at s and at s'. Random numbers are drawn in `CQLAgent.loss_terms`'s order
    (policy sample at s, backup sample at s', uniform actions, N samples at s, N samples at s')."""
    torch.manual_seed(seed)
    cfg = agent.cfg
    bsz, a_dim = b.action.shape
    n, e = cfg.num_random_actions, cfg.critic_ensemble_n

    def stats(x):
        mean, raw = agent.actor.net(x).chunk(2, dim=-1)
        std = torch.exp(raw + math.log(cfg.actor_init_std)).clamp(*cfg.actor_std_limits)
        return mean.clamp(*cfg.actor_mean_limits).detach(), std.detach()

    def draw(mean, std, k):
        mean, std = mean.unsqueeze(1).expand(-1, k, -1), std.unsqueeze(1).expand(-1, k, -1)
        a = torch.tanh(mean + std * torch.randn(bsz, k, a_dim))
        return a, TransformedDistribution(Independent(Normal(mean, std), 1), [TanhTransform()]).log_prob(a)

    s, s2 = b.critic_obs, b.critic_next_obs
    mean, std = stats(s)
    mean2, std2 = stats(s2)
    torch.randn(bsz, a_dim)  # the actor loss's own sample at s
    with torch.no_grad():
        a_backup, _ = draw(mean2, std2, 1)
        q_next_t = torch.stack(
            [_q(agent.critic_target, i, s2.unsqueeze(1), a_backup)[:, 0] for i in range(e)]
        )
        y = b.reward + (1 - b.done) * cfg.discount * q_next_t.min(0).values
        a_rand = torch.empty(bsz, n, a_dim).uniform_(-1, 1)
        a_curr, logp_curr = draw(mean, std, n)
        a_next, logp_next = draw(mean2, std2, n)
    w = agent.log_cql_weight.exp().detach()
    g = floor.unsqueeze(1)
    loss = 0.0
    for i in range(e):
        q_data = _q(agent.critic, i, s, b.action)
        td = ((q_data - y) ** 2 * b.td_mask).sum() / b.td_mask.sum()
        q_curr = torch.maximum(_q(agent.critic, i, s.unsqueeze(1), a_curr), g)
        q_next = torch.maximum(_q(agent.critic, i, s.unsqueeze(1), a_next), g)
        cat = torch.cat(
            [
                _q(agent.critic, i, s.unsqueeze(1), a_rand) - a_dim * math.log(0.5),
                q_next - logp_next,
                q_curr - logp_curr,
            ],
            dim=1,
        )
        gap = torch.logsumexp(cat, dim=1).mean() - q_data.mean()
        loss = loss + td + w * (cfg.min_q_weight * gap - cfg.target_q_gap)
    return loss


def _critic_loss(policy, b, seed: int):
    torch.manual_seed(seed)
    terms, info = policy.agent.loss_terms(b)
    return terms["critic"], info


@pytest.mark.parametrize(
    "case, floor", [("binds", [50.0, -50.0] * 3), ("never binds", [-1e4] * 6)], ids=["binds", "never-binds"]
)
def test_calql_critic_loss_matches_independent_computation(case, floor):
    torch.manual_seed(0)
    policy = make_policy("calql", target_q_gap=1.0)
    batch = window_batch(policy.config, batch_size=6, seed=42)
    batch["next.done"][1] = True
    b = policy._transitions(batch)
    b.mc_return = torch.tensor(floor)

    ours, info = _critic_loss(policy, b, seed=7)
    ref = _reference_critic_loss(policy.agent, b, b.mc_return, seed=7)
    torch.testing.assert_close(ours, ref, rtol=1e-4, atol=1e-5)
    params = list(policy.agent.critic.parameters())
    for g, h in zip(torch.autograd.grad(ours, params), torch.autograd.grad(ref, params), strict=True):
        torch.testing.assert_close(g, h, rtol=1e-4, atol=1e-6)

    # A fresh critic's values lie near 0: a floor of +50 replaces all of them, one of -50 none.
    assert info["calql_floor_rate"].item() == (0.5 if case == "binds" else 0.0)
    b.mc_return = None  # plain CQL on the same samples
    plain, _ = _critic_loss(policy, b, seed=7)
    if case == "binds":
        assert ours.item() > plain.item() + 1.0  # the floored values raise the log-sum-exp
    else:
        torch.testing.assert_close(ours, plain)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    # Episodes of 4, 3 and 5 frames; the first two end with done and reward 0, the last is truncated.
    return make_synthetic_dataset(tmp_path_factory.mktemp("calql") / "ds", lengths=(4, 3, 5))


def test_returns_to_go_of_a_dataset(dataset):
    gamma = 0.9
    got = returns_to_go(dataset.meta, gamma, "dataset").numpy()

    def episode(length, last_reward):  # G_t = sum_k gamma^k r_{t+k} to the episode's last frame
        r = [-1.0] * (length - 1) + [last_reward]
        return [sum(gamma**k * x for k, x in enumerate(r[t:])) for t in range(length)]

    want = episode(4, 0.0) + episode(3, 0.0) + episode(5, -1.0)
    np.testing.assert_allclose(got, want, rtol=1e-6)
    # From episode ends alone (datasets without rewards): -1 per step, 0 on every episode's last frame.
    np.testing.assert_allclose(
        returns_to_go(dataset.meta, gamma, "episode_end").numpy(),
        episode(4, 0.0) + episode(3, 0.0) + episode(5, 0.0),
        rtol=1e-6,
    )


def test_the_policy_looks_up_each_frames_return_from_its_training_batch(dataset):
    from lerobot.policies.factory import make_policy as lerobot_make_policy
    from lerobot.utils.constants import ACTION
    from lerobot.utils.feature_utils import dataset_to_policy_features

    features = dataset_to_policy_features(dataset.meta.features)
    cfg = make_config(
        "calql_ext",
        discount=0.9,
        input_features={k: ft for k, ft in features.items() if k.startswith("observation.")},
        output_features={ACTION: features[ACTION]},
    )
    policy = lerobot_make_policy(cfg, ds_meta=dataset.meta)
    table = returns_to_go(dataset.meta, 0.9, "dataset")
    torch.testing.assert_close(policy.mc_returns, table)
    assert "mc_returns" not in policy.state_dict()  # the dataset's, not the model's: not in checkpoints

    data = InMemoryWindowDataset(dataset, {k: [i / 10 for i in v] for k, v in _windows(cfg).items()})
    batch = data[torch.arange(data.num_frames)]
    b = policy._transitions(batch)
    torch.testing.assert_close(b.mc_return, table[batch["index"]])
    del batch["index"]
    with pytest.raises(MissingReturnsError, match="needs each frame's 'index'"):
        policy._transitions(batch)
    assert lookup(table, {"index": torch.tensor([0, 11])}).tolist() == [table[0].item(), table[11].item()]


def test_a_dataset_without_rewards_has_returns_only_from_its_episode_ends(tmp_path):
    ds = make_synthetic_dataset(tmp_path / "ds", lengths=(3, 2), rewards=False)
    with pytest.raises(MissingReturnsError, match="has no 'next.reward'"):
        returns_to_go(ds.meta, 0.9, "dataset")
    assert returns_to_go(ds.meta, 0.5, "episode_end").tolist() == [-1.5, -1.0, 0.0, -1.0, 0.0]


def _windows(cfg) -> dict[str, list[int]]:
    return {k: cfg.observation_delta_indices for k in cfg.input_features}
