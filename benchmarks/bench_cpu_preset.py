"""CQL-family updates per second at the study's `cpu` preset: before (baseline) and after three changes.

1. The critics' state-action pairs. The critic loss evaluates each critic on B states times K = 1 + 3N
   actions (data, uniform, pi(s), pi(s')). Before, every pair [z_b, a_bk] was concatenated and the MLP
   ran on [E, B * K, Z + A]; now the first layer is split into z_b W_z + a_bk W_a
   (`lerobot_histcql.networks`), so the state part is computed once per state. The gain grows with the
   state embedding's width Z: 19 for plain CQL on OpenDoor, 38 for CQL-EXT's two-step window, 256 for
   CQL-RNN's recurrent critics.
2. The optimizer: LeRobot's `adam` (PyTorch's per-tensor loop) before, the policies' `fused_adam` preset
   (one fused pass per parameter) now.
3. Denormal floats (`flush_denormal`, on by default on CPU). A freshly initialised policy has none, so
   changes 1-2 are timed at initialisation; this one is timed on a policy first trained for
   `--trained-updates` on the same fixed batch. By then the critics' values have spread out, the
   log-sum-exp's softmax weights over the 31 actions underflow (below 1.2e-38) and, without flushing, the
   critics' backward matmuls meet denormal inputs, which x86 handles in microcode.

Setting: `lerobot_histcql/presets/cql_cpu.yaml` (actor (1024, 1024), critics (128, 128), batch 128,
10 + 10 + 10 CQL samples), sequence length 2, OpenDoor's observation widths (state 12, environment 7),
one thread (a study job's share of the cores). One update = the policy's `forward` + backward +
optimizer step + `update()`, on one fixed random batch; the variants time copies of the same policy in
interleaved rounds.

    .venv/bin/python benchmarks/bench_cpu_preset.py [--updates 20] [--rounds 5] [--trained-updates 2500]
        [--policies cql cql_ext cql_rnn]
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import asdict
from pathlib import Path

import torch
from lerobot.optim import AdamConfig

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import median, other_cpu_percent, preset_policy_config, random_policy_batch, table, update_step  # noqa: E402

import lerobot_histcql.policies  # noqa: E402, F401  (registers the policy types)
from lerobot_histcql.networks import CriticEnsemble  # noqa: E402


def concatenated_pairs(
    self: CriticEnsemble, z: torch.Tensor, actions: torch.Tensor, detach_params: bool = False
):
    """The baseline: `CriticEnsemble.forward` with every [z_b, a_bk] pair materialised."""
    e = self.ensemble_size
    single = actions.dim() == 2
    if single:
        actions = actions.unsqueeze(1)
    b, k, _ = actions.shape
    if z.dim() == 2:
        z = z.unsqueeze(0).expand(e, -1, -1)
    z = z.unsqueeze(2).expand(-1, -1, k, -1)
    a = actions.unsqueeze(0).expand(e, -1, -1, -1)
    x = torch.cat([z, a], dim=-1).reshape(e, b * k, -1)
    q = self.net(x, detach_params=detach_params).reshape(e, b, k)
    return q[..., 0] if single else q


def make_update(policy_type: str, fused_adam: bool):
    """One update of `policy_type` at the cpu preset on a fixed random batch (seeded: every call of this
    function builds the same policy)."""
    from lerobot.policies.factory import get_policy_class

    cfg, batch_size = preset_policy_config(policy_type, "cql_cpu.yaml")
    torch.manual_seed(0)
    policy = get_policy_class(policy_type)(cfg)
    policy.metrics_as_floats = False
    adam = policy.config.get_optimizer_preset()  # what both trainers build
    opt = (adam if fused_adam else AdamConfig(**asdict(adam))).build(policy.get_optim_params())
    batch = random_policy_batch(cfg, batch_size)
    return update_step(policy, opt, batch)


def updates_per_s(update, n: int) -> float:
    start = time.perf_counter()
    for _ in range(n):
        update()
    return n / (time.perf_counter() - start)


# (critic evaluation, optimizer) of each variant; the first is the baseline, the last ours
VARIANTS = {
    "before": (concatenated_pairs, False),
    "split first layer": (CriticEnsemble.forward, False),
    "+ fused adam (now)": (CriticEnsemble.forward, True),
}


def trained_flush_rates(policy_type: str, trained_updates: int, n: int, rounds: int) -> dict[bool, float]:
    """Median updates/s with denormal flushing off and on, after `trained_updates` updates."""
    update = make_update(policy_type, fused_adam=True)
    torch.set_flush_denormal(True)  # train quickly to the state where denormals appear
    for _ in range(trained_updates):
        update()
    rates: dict[bool, list[float]] = {False: [], True: []}
    for _ in range(rounds):
        for flush in rates:
            torch.set_flush_denormal(flush)
            update()
            rates[flush].append(updates_per_s(update, n))
    torch.set_flush_denormal(True)
    return {flush: median(r) for flush, r in rates.items()}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--updates", type=int, default=20, help="updates per timed block")
    p.add_argument("--rounds", type=int, default=5, help="interleaved rounds (medians are reported)")
    p.add_argument("--policies", nargs="+", default=["cql", "cql_ext", "cql_rnn"])
    p.add_argument(
        "--trained-updates", type=int, default=2500, help="updates before timing flush_denormal (0: skip)"
    )
    args = p.parse_args()
    torch.set_num_threads(1)
    names = list(VARIANTS)
    rows, ratios = [], {}
    for policy_type in args.policies:
        updates = {name: make_update(policy_type, fused) for name, (_, fused) in VARIANTS.items()}
        rates: dict[str, list[float]] = {name: [] for name in names}
        for _ in range(args.rounds):
            for name, (forward, _) in VARIANTS.items():
                CriticEnsemble.forward = forward
                updates[name]()  # warm-up: first-call allocations
                rates[name].append(updates_per_s(updates[name], args.updates))
        CriticEnsemble.forward = VARIANTS[names[-1]][0]
        med = {name: median(r) for name, r in rates.items()}
        paired = median([o / b for o, b in zip(rates[names[-1]], rates[names[0]], strict=True)])
        ratios[policy_type] = med[names[-1]] / med[names[0]]
        rows.append(
            [policy_type, *(f"{med[n]:.1f}" for n in names), f"{ratios[policy_type]:.2f}x", f"{paired:.2f}x"]
        )
    print(
        f"updates/s, one thread, medians of {args.rounds} rounds of {args.updates} updates; "
        f"other processes' CPU right after: {other_cpu_percent(0.5):.0f}% of a core"
    )
    print(table(rows, ["policy", *names, "now / before", "paired per round"]))
    flush_ratios = {}
    if args.trained_updates > 0:
        rows = []
        for policy_type in args.policies:
            rate = trained_flush_rates(policy_type, args.trained_updates, args.updates, args.rounds)
            flush_ratios[policy_type] = rate[True] / rate[False]
            rows.append(
                [policy_type, f"{rate[False]:.1f}", f"{rate[True]:.1f}", f"{flush_ratios[policy_type]:.2f}x"]
            )
        print(
            f"\nafter {args.trained_updates} updates on the fixed batch (ours, medians of {args.rounds} rounds)"
        )
        print(table(rows, ["policy", "denormals kept", "flush_denormal (now)", "ratio"]))
    print("ratio now / before: " + ", ".join(f"{k} {v:.2f}x" for k, v in ratios.items()))
    if flush_ratios:
        print(
            "ratio flush_denormal / kept, trained: "
            + ", ".join(f"{k} {v:.2f}x" for k, v in flush_ratios.items())
        )


if __name__ == "__main__":
    main()
