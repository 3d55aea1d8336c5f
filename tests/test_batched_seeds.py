"""Batched seeds (`lerobot_histcql.training.batched_seeds`): S seeds trained as one batched computation
give what S separate runs give.

The acceptance criterion: for every policy type, updates of a `SeedBatch` of seeds 0, 1, 2 leave every
parameter and buffer of seed s within 1e-5 (relative) of a separate copy of seed s trained as the fast
trainer trains it (forward, backward, clip, the preset optimizer's step, `update()`) on the same batches
and the same random draws (`randomness="same"`, both sides seeded alike before each update).
"""

from __future__ import annotations

import copy

import draccus
import pytest
import torch
from histcql_helpers import make_config, make_synthetic_dataset, tiny_kwargs
from lerobot.datasets.factory import resolve_delta_timestamps
from lerobot.policies.factory import make_policy
from lerobot.utils.constants import ACTION
from lerobot.utils.feature_utils import dataset_to_policy_features

from lerobot_histcql.data.in_memory import InMemoryWindowDataset
from lerobot_histcql.networks import TanhGaussianActor
from lerobot_histcql.policies import POLICY_TYPES
from lerobot_histcql.training.batched_seeds import (
    SeedBatch,
    clip_grad_norm_per_seed_,
    seed_policies,
    stack_batches,
)

SEEDS = (0, 1, 2)
BATCH = 8
TOLERANCE = 1e-5


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    return make_synthetic_dataset(tmp_path_factory.mktemp("batched_seeds") / "ds", lengths=(9, 6, 7))


def _config(policy_type: str, dataset, **overrides):
    """A tiny config of `policy_type` on the synthetic dataset's low-dimensional features."""
    features = dataset_to_policy_features(dataset.meta.features)
    inputs = {k: f for k, f in features.items() if k.startswith("observation.")}
    return make_config(
        policy_type, input_features=inputs, output_features={ACTION: features[ACTION]}, **overrides
    )


def _batches(cfg, dataset, step: int) -> list[dict[str, torch.Tensor]]:
    """Each seed's own minibatch of windows, sampled as the fast trainer samples (its generator at seed +
    step)."""
    data = InMemoryWindowDataset(dataset, resolve_delta_timestamps(cfg, dataset.meta))
    return [data.sample(BATCH, generator=torch.Generator().manual_seed(s + step)) for s in SEEDS]


def _separate_update(policy, optimizer, batch, grad_clip: float) -> torch.Tensor:
    """One update as `FastTrainer.update_policy` does it."""
    loss, _ = policy.forward(batch)
    loss.backward()
    if grad_clip > 0:
        torch.nn.utils.clip_grad_norm_(policy.parameters(), grad_clip)
    optimizer.step()
    optimizer.zero_grad(set_to_none=True)
    policy.update()
    return loss.detach()


def _relative_difference(a: torch.Tensor, b: torch.Tensor) -> float:
    """max |a - b| / max |b| over one tensor (0 for two zero tensors)."""
    a, b = a.double(), b.double()
    return ((a - b).abs().max() / b.abs().max().clamp_min(1e-30)).item()


def _train_both(policy_type: str, dataset, updates: int = 2, **overrides):
    """`updates` steps of a SeedBatch and of separate copies; returns both sides' policies and losses."""
    cfg = _config(policy_type, dataset, **overrides)
    batched = seed_policies(lambda: make_policy(cfg, ds_meta=dataset.meta), SEEDS)
    separate = [copy.deepcopy(p) for p in batched]
    for p in separate:
        p.metrics_as_floats = False  # as the fast trainer runs them
    seeds = SeedBatch(batched, randomness="same")
    preset = cfg.get_optimizer_preset()
    optimizers = [preset.build(p.get_optim_params()) for p in separate]
    losses_batched, losses_separate = [], []
    for step in range(updates):
        batches = _batches(cfg, dataset, step)
        torch.manual_seed(100 + step)
        losses_batched.append(seeds.update(stack_batches(batches))[0])
        one = []
        for policy, optimizer, batch in zip(separate, optimizers, batches, strict=True):
            torch.manual_seed(100 + step)  # the same draws as the batched update's (randomness="same")
            one.append(_separate_update(policy, optimizer, batch, preset.grad_clip_norm))
        losses_separate.append(torch.stack(one))
    return seeds, separate, torch.stack(losses_batched), torch.stack(losses_separate)


def _max_difference(seeds: SeedBatch, separate) -> float:
    worst = 0.0
    for s, policy in enumerate(separate):
        mine = dict(seeds.policies[s].named_parameters()) | dict(seeds.policies[s].named_buffers())
        theirs = dict(policy.named_parameters()) | dict(policy.named_buffers())
        assert mine.keys() == theirs.keys()
        for name, value in theirs.items():
            # through the policy's own views and in the stacked storage: the same numbers
            assert torch.equal(mine[name], (seeds.params | seeds.buffers)[name][s])
            if value.dtype.is_floating_point:
                worst = max(worst, _relative_difference(mine[name], value))
            else:
                assert torch.equal(mine[name], value), name  # e.g. the update counters
    return worst


def _warm_start(policy_type: str) -> dict:
    """One BC warm-start update, then the method's own objective (the study's cpu preset has one)."""
    return {"bc_start_steps": 1} if policy_type not in ("bc", "bc_rnn") else {}


@pytest.mark.parametrize("policy_type", POLICY_TYPES)
def test_a_batched_update_is_the_separate_updates(policy_type, dataset):
    seeds, separate, batched_losses, separate_losses = _train_both(
        policy_type, dataset, **_warm_start(policy_type)
    )
    torch.testing.assert_close(batched_losses, separate_losses, rtol=1e-5, atol=1e-6)
    worst = _max_difference(seeds, separate)
    print(f"{policy_type}: max relative parameter difference {worst:.2e}")
    assert worst <= TOLERANCE
    # the seeds did start apart and moved apart: no seed is another one's copy
    first = dict(seeds.policies[0].named_parameters())
    assert all(
        not torch.equal(first[n], p)
        for s in (1, 2)
        for n, p in seeds.policies[s].named_parameters()
        if p.requires_grad
    )


def test_gradient_clipping_is_per_seed(dataset):
    # A norm small enough to clip every seed, each by its own factor.
    seeds, separate, _, _ = _train_both("cql", dataset, updates=1, grad_clip_norm=0.05)
    assert seeds.grad_clip_norm == 0.05
    assert _max_difference(seeds, separate) <= TOLERANCE


def test_clip_grad_norm_per_seed_is_clip_grad_norm_of_each_seed():
    g = torch.Generator().manual_seed(0)
    grads = [torch.randn(3, 4, 5, generator=g), torch.randn(3, 7, generator=g) * 10]
    expected = []
    for s in range(3):
        params = [torch.zeros_like(x[s], requires_grad=True) for x in grads]
        for p, x in zip(params, grads, strict=True):
            p.grad = x[s].clone()
        norm = torch.nn.utils.clip_grad_norm_(params, 2.0)
        expected.append((norm, [p.grad for p in params]))
    norms = clip_grad_norm_per_seed_(grads, 2.0)
    for s, (norm, clipped) in enumerate(expected):
        torch.testing.assert_close(norms[s], norm)
        for x, c in zip(grads, clipped, strict=True):
            torch.testing.assert_close(x[s], c)


def test_same_randomness_draws_what_an_unbatched_run_draws():
    """What the equivalence test relies on: under vmap(randomness="same"), the losses' random draws (the
    actor's samples, in-place uniform CQL actions) are those one unbatched call makes from the same state."""
    mean, std = torch.randn(3, 6, 4), torch.rand(3, 6, 4) + 0.1

    def draws(m: torch.Tensor, s: torch.Tensor):
        a, log_prob = TanhGaussianActor.sample(m, s)
        a_n, log_prob_n = TanhGaussianActor.sample(m, s, 5)
        uniform = m.new_empty(6, 5, 4).uniform_(-1.0, 1.0)
        return a, log_prob, a_n, log_prob_n, uniform

    torch.manual_seed(3)
    batched = torch.func.vmap(draws, randomness="same")(mean, std)
    for s in range(3):
        torch.manual_seed(3)
        for got, want in zip(batched, draws(mean[s], std[s]), strict=True):
            torch.testing.assert_close(got[s], want)


def test_views_write_through_to_the_stacked_tensors(dataset):
    policies = seed_policies(lambda: make_policy(_config("cql", dataset), ds_meta=dataset.meta), SEEDS)
    seeds = SeedBatch(policies)
    policies[1].update()  # a per-seed soft update and counter step, through the views
    assert seeds.buffers["agent.num_updates"].tolist() == [0, 1, 0]
    name = "agent.critic_target.net.layers.0.weight"
    torch.testing.assert_close(seeds.params[name][1], dict(policies[1].named_parameters())[name])
    with torch.no_grad():
        seeds.params["agent.log_alpha"].add_(1.0)  # and the stacked storage is each policy's
    assert [p.agent.log_alpha.item() for p in policies] == seeds.params["agent.log_alpha"].tolist()


@pytest.mark.parametrize("policy_type", ["cql_rnn", "iql_ext"])
def test_each_seed_saves_loads_and_acts_as_its_separate_copy(policy_type, dataset, tmp_path):
    """Per-seed code runs on the views unchanged: `save_pretrained` writes seed s's own weights,
    `from_pretrained` reads them back, and `select_action` acts as the separately trained copy."""
    seeds, separate, _, _ = _train_both(policy_type, dataset, updates=1)
    frame = {k: v[:, -1] for k, v in _batches(seeds.policies[0].config, dataset, 0)[0].items()
             if k.startswith("observation.") and not k.endswith("_is_pad")}  # fmt: skip
    for s in (0, 2):
        seeds.policies[s].save_pretrained(tmp_path / f"seed{s}")
        loaded = type(separate[s]).from_pretrained(tmp_path / f"seed{s}")
        saved = loaded.state_dict()
        for name, value in separate[s].state_dict().items():
            torch.testing.assert_close(saved[name], value, rtol=TOLERANCE, atol=0.0)
        for policy in (seeds.policies[s], separate[s], loaded):
            policy.eval()
            policy.reset()
        action = seeds.policies[s].select_action(frame)
        torch.testing.assert_close(action, separate[s].select_action(frame), rtol=1e-4, atol=1e-6)
        torch.testing.assert_close(loaded.select_action(frame), action)


@pytest.mark.parametrize("policy_type", POLICY_TYPES)
def test_each_seed_starts_from_its_separate_runs_weights(policy_type, dataset):
    cfg = _config(policy_type, dataset)

    def make():
        return make_policy(cfg, ds_meta=dataset.meta)

    seeds = SeedBatch(seed_policies(make, SEEDS))
    for s in SEEDS:
        (alone,) = seed_policies(make, [s])
        ours = seeds.policies[s].state_dict()
        assert ours.keys() == alone.state_dict().keys()
        assert all(torch.equal(ours[k], v) for k, v in alone.state_dict().items())


@pytest.mark.parametrize("seed", [0, 1])
def test_the_fast_trainer_starts_from_the_same_weights(seed, dataset, tmp_path):
    """The policy a `lerobot-histcql-train --seed=S` run builds is seed S's of a SeedBatch."""
    from lerobot_histcql.training.config import FastTrainConfig
    from lerobot_histcql.training.fast_train import FastTrainer

    tiny = [f"--policy.{k}=[{','.join(map(str, v))}]" if isinstance(v, tuple) else f"--policy.{k}={v}"
            for k, v in tiny_kwargs("cql").items()]  # fmt: skip
    args = [
        f"--dataset.repo_id={dataset.repo_id}",
        f"--dataset.root={dataset.root}",
        "--policy.type=cql",
        "--policy.device=cpu",
        *tiny,
        f"--seed={seed}",
        "--batch_size=8",
        "--steps=1",
        f"--output_dir={tmp_path / 'run'}",
    ]
    trainer = FastTrainer(draccus.parse(FastTrainConfig, args=args))
    seeds = SeedBatch(
        seed_policies(lambda: make_policy(trainer.cfg.policy, ds_meta=trainer.dataset_meta), SEEDS)
    )
    expected = trainer.policy.state_dict()
    ours = seeds.policies[seed].state_dict()
    assert all(torch.equal(ours[k], v) for k, v in expected.items())
