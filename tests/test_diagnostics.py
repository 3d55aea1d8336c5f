"""Critic diagnostics: Monte-Carlo returns, the reward's Q bounds and the out-of-bounds warning."""

from __future__ import annotations

import logging

import numpy as np
import pytest
import torch
from histcql_helpers import make_synthetic_dataset, tiny_kwargs
from lerobot.configs import PreTrainedConfig
from lerobot.datasets.factory import resolve_delta_timestamps
from lerobot.policies.factory import make_policy, make_pre_post_processors

import lerobot_histcql.policies  # noqa: F401
from lerobot_histcql.data.in_memory import InMemoryWindowDataset
from lerobot_histcql.diagnostics import CriticDiagnostics, discounted_returns, q_bounds


def test_discounted_returns_by_direct_sums():
    rng = np.random.default_rng(0)
    rewards = rng.choice([-1.0, 0.0], size=12)
    ends = np.zeros(12, dtype=bool)
    ends[[4, 11]] = True
    got = discounted_returns(rewards, ends, 0.9)
    for t in range(12):
        end = 4 if t <= 4 else 11
        assert got[t] == pytest.approx(sum(0.9 ** (k - t) * rewards[k] for k in range(t, end + 1)))


def test_q_bounds_of_sparse_rewards():
    assert q_bounds(-1.0, 0.0, 0.99) == pytest.approx((-100.0, 0.0))
    assert q_bounds(0.0, 1.0, 0.9) == pytest.approx((0.0, 10.0))


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    ds = make_synthetic_dataset(tmp_path_factory.mktemp("diag") / "diag", repo_id="test/diag")
    cfg = PreTrainedConfig.get_choice_class("cql")(device="cpu", **tiny_kwargs("cql"))
    policy = make_policy(cfg, ds_meta=ds.meta)
    pre, _ = make_pre_post_processors(cfg, dataset_stats=ds.meta.stats)
    data = InMemoryWindowDataset(ds, resolve_delta_timestamps(cfg, ds.meta))
    return policy, pre, data


def test_diagnostics_compare_q_with_the_returns(setup, caplog):
    policy, pre, data = setup
    diag = CriticDiagnostics.for_policy(policy, data)
    rewards = data.columns["next.reward"].numpy()
    ends = data.is_last_frame.numpy()
    expected = discounted_returns(rewards, ends, policy.config.discount)[diag.rows.numpy()].mean()
    with caplog.at_level(logging.WARNING):
        stats = diag(policy, pre)
    assert stats["diag/mc_return"] == pytest.approx(expected, rel=1e-5)
    q = policy.q_values(pre(data[diag.rows]))
    assert stats["diag/q_data"] == pytest.approx(q.mean().item(), rel=1e-5)
    # A fresh critic's Q is near 0, inside [-100, 0] only partly; push it far out to see the warning.
    last = policy.agent.critic.net.layers[-1]
    with torch.no_grad():
        last.bias.fill_(500.0)
    caplog.clear()
    with caplog.at_level(logging.WARNING):
        stats = diag(policy, pre)
    assert stats["diag/q_out_of_bounds"] == 1.0
    assert any("outside the reward's Q bounds [-100.0, 0.0]" in r.getMessage() for r in caplog.records)
    with torch.no_grad():
        last.bias.fill_(-50.0)
        last.weight.zero_()
    assert diag(policy, pre)["diag/q_out_of_bounds"] == 0.0


def test_no_diagnostics_without_critics(tmp_path):
    ds = make_synthetic_dataset(tmp_path / "bc", repo_id="test/bc")
    cfg = PreTrainedConfig.get_choice_class("bc")(device="cpu", **tiny_kwargs("bc"))
    policy = make_policy(cfg, ds_meta=ds.meta)
    assert CriticDiagnostics.for_policy(policy, InMemoryWindowDataset(ds)) is None
