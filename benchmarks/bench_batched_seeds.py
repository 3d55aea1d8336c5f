"""Batched seeds: per-seed updates/s of S seeds trained as one `SeedBatch` vs one policy trained alone.

A study trains each configuration on several seeds, on the CPU as separate runs of one thread each. A
`SeedBatch` (`lerobot_histcql.training.batched_seeds`) trains S of them as one computation: every matmul
becomes a batched matmul over the seeds, and one Adam steps the stacked parameters. Whether that is
faster per seed than S separate runs depends on how much better the batched kernels use the machine than
the single ones: on a GPU, where one small run leaves most of the chip idle, it should be; on one CPU
thread, whose matmuls are already compute-bound at these sizes, it may not be.

Setting: the study's `cpu` preset (`lerobot_histcql/presets/cql_cpu_warm_start.yaml`: actor (1024, 1024),
critics (128, 128), batch 128, 10 + 10 + 10 CQL samples, the BC warm start), sequence length 2 for
cql_ext and cql_rnn, OpenDoor's observation widths (state 12, environment 7; action 11). One update of
the separate policy = `forward` + backward + the preset's fused Adam step + `update()`, as the fast
trainer runs it; one update of a SeedBatch = `SeedBatch.update` (vmap of grad_and_value over the seeds,
one Adam step, each seed's `update()`), each seed on its own random batch. The variants are timed in
interleaved rounds in one process; per-seed rate = S x batched updates/s.

    .venv/bin/python benchmarks/bench_batched_seeds.py [--updates 10] [--rounds 5] [--seeds 3 5]
        [--policies cql cql_ext cql_rnn] [--device cuda] [--threads 1]
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path

import torch
from lerobot.policies.factory import get_policy_class

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import median, other_cpu_percent, preset_policy_config, random_policy_batch, table, update_step  # noqa: E402

import lerobot_histcql.policies  # noqa: E402, F401  (registers the policy types)
from lerobot_histcql.training.batched_seeds import SeedBatch, seed_policies, stack_batches  # noqa: E402

PRESET = "cql_cpu_warm_start.yaml"


def separate_update(policy_type: str, device: str) -> Callable[[], None]:
    """One update of one policy, as the fast trainer runs it."""
    cfg, batch_size = preset_policy_config(policy_type, PRESET, device)
    (policy,) = seed_policies(lambda: get_policy_class(policy_type)(cfg).to(device), [0])
    policy.metrics_as_floats = False
    optimizer = cfg.get_optimizer_preset().build(policy.get_optim_params())
    batch = random_policy_batch(cfg, batch_size, 0, device)
    return update_step(policy, optimizer, batch)


def batched_update(policy_type: str, num_seeds: int, device: str) -> Callable[[], None]:
    """One `SeedBatch.update` of `num_seeds` seeds, each on its own batch."""
    cfg, batch_size = preset_policy_config(policy_type, PRESET, device)
    seeds = list(range(num_seeds))
    policies = seed_policies(lambda: get_policy_class(policy_type)(cfg).to(device), seeds)
    seed_batch = SeedBatch(policies)
    batch = stack_batches([random_policy_batch(cfg, batch_size, s, device) for s in seeds])
    return lambda: seed_batch.update(batch)


def updates_per_s(update: Callable[[], None], n: int, device: str) -> float:
    sync = torch.cuda.synchronize if device.startswith("cuda") else lambda: None
    sync()
    start = time.perf_counter()
    for _ in range(n):
        update()
    sync()
    return n / (time.perf_counter() - start)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--updates", type=int, default=10, help="updates per timed block")
    p.add_argument("--rounds", type=int, default=5, help="interleaved rounds (medians are reported)")
    p.add_argument("--seeds", type=int, nargs="+", default=[3, 5], help="seed counts S to batch")
    p.add_argument("--policies", nargs="+", default=["cql", "cql_ext", "cql_rnn"])
    p.add_argument("--device", default="cpu")
    p.add_argument("--threads", type=int, default=1, help="CPU threads (a study job's share: 1)")
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    variants = ["separate", *(f"S={s}" for s in args.seeds)]
    rows, ratios = [], {}
    for policy_type in args.policies:
        updates = {"separate": separate_update(policy_type, args.device)}
        updates |= {f"S={s}": batched_update(policy_type, s, args.device) for s in args.seeds}
        seeds_of = {"separate": 1} | {f"S={s}": s for s in args.seeds}
        # per-seed updates/s of each variant, one entry per round
        rates: dict[str, list[float]] = {v: [] for v in variants}
        for _ in range(args.rounds):
            for v in variants:
                updates[v]()  # warm-up: first-call allocations
                rates[v].append(seeds_of[v] * updates_per_s(updates[v], args.updates, args.device))
        med = {v: median(r) for v, r in rates.items()}
        for v in variants[1:]:
            ratios[f"{policy_type} {v}"] = med[v] / med["separate"]
        rows.append(
            [
                policy_type,
                *(f"{med[v]:.1f}" for v in variants),
                *(f"{med[v] / med['separate']:.2f}x" for v in variants[1:]),
            ]
        )
    where = f"{args.device}" + (f", {args.threads} thread(s)" if args.device == "cpu" else "")
    print(
        f"per-seed updates/s ({where}), medians of {args.rounds} interleaved rounds of {args.updates} "
        f"updates; other processes' CPU right after: {other_cpu_percent(0.5):.0f}% of a core"
    )
    print(table(rows, ["policy", *variants, *(f"{v} / separate" for v in variants[1:])]))
    print("per-seed ratio batched / separate: " + ", ".join(f"{k} {v:.2f}x" for k, v in ratios.items()))


if __name__ == "__main__":
    main()
