"""CQL updates per second in the thesis setting: our `cql` policy vs robomimic 0.3.0 vs d3rlpy 2.8.1.

Setting (issue 4): observation 30-D, action 11-D, batch 256, actor and critics (256, 512, 256), two
critics, 10 uniform + 10 current-policy + 10 next-policy samples in the log-sum-exp, one backup sample.
One update = our policy's `forward` + backward + Adam step + `update()` (what `lerobot-train` runs),
robomimic's `CQL.train_on_batch`, or d3rlpy's `CQL.update`, each on the same random data.

Our optimizer is the policy's preset, as both trainers build it (PyTorch's fused Adam). On the CPU, a
second row times our policy with `retain_cpu_memory=False` (glibc's default malloc, which
page-faults the update's large temporaries in again on every allocation), a third with LeRobot's plain
`adam` (one Python-level op per tensor and step); `--retained-others` also times
robomimic and d3rlpy with the same memory retention, to show what is the allocator and what the update.

Printed beside each figure: the analytic FLOP count of one update at the minimal count, the measured
float32 matmul rate of this machine, and the CPU use of every other process during each timed block
(other load ruins these figures: run on a quiet machine).

    .venv/bin/python benchmarks/bench_cql.py                        # ours only
    .venv/bin/python benchmarks/bench_cql.py --others /tmp/bench-venv/bin/python   # + robomimic, d3rlpy
    .venv/bin/python benchmarks/bench_cql.py --device cuda --updates 200           # on a GPU
    .venv/bin/python benchmarks/bench_cql.py --setting small --updates 30 --others /tmp/bench-venv/bin/python
                                            # (128, 128) nets, batch 128: the CPU preset's critic size

robomimic and d3rlpy live in their own venv, never in .venv (d3rlpy pins gymnasium 1.0). That venv
reads torch from .venv through a .pth file and gets the two libraries without their dependency pins:

    "$(.venv/bin/python -c 'import sys; print(sys._base_executable)')" -m venv /tmp/bench-venv  # .venv's Python 3.12
    echo "$PWD/.venv/lib/python3.12/site-packages" > /tmp/bench-venv/lib/python3.12/site-packages/zz_main.pth
    /tmp/bench-venv/bin/pip install --no-deps robomimic==0.3.0 d3rlpy==2.8.1 gym==0.26.2 gym-notices six \
        structlog colorama dataclasses-json marshmallow typing-inspect mypy-extensions scikit-learn scipy \
        joblib threadpoolctl narwhals
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import timed_block  # noqa: E402

OBS, ACT, BATCH, HIDDEN, N, ENSEMBLE = 30, 11, 256, (256, 512, 256), 10, 2
# --setting: the thesis' networks (the default), or the small CPU setting of issue 11's update-rate goal
# ((128, 128) actor and critics, batch 128; >= 3x d3rlpy), where per-operation overhead dominates.
SETTINGS = {"thesis": (256, (256, 512, 256)), "small": (128, (128, 128))}


def use_setting(name: str) -> None:
    """Set the batch size and hidden layers every function below reads."""
    global BATCH, HIDDEN
    BATCH, HIDDEN = SETTINGS[name]


# Whether each implementation, as its users run it, keeps freed CPU memory (see lerobot_histcql.cpu_memory).
MALLOC_AS_SHIPPED = {"ours": "retain", "robomimic": "default", "d3rlpy": "default"}


# ---- measurement helpers ---------------------------------------------------------------------------


def mlp_flops(rows: int, dims: list[int], passes: float) -> float:
    """2 * in * out multiply-adds per row and layer, times `passes` (1 forward, 3 fwd+bwd, 2 fwd+input-grad)."""
    return sum(2.0 * rows * a * b for a, b in zip(dims[:-1], dims[1:], strict=True)) * passes


def cql_update_flops() -> float:
    """Matmul FLOPs of one CQL update at the minimal count (what any implementation must compute)."""
    actor = [OBS, *HIDDEN, 2 * ACT]
    critic = [OBS + ACT, *HIDDEN, 1]
    f = mlp_flops(BATCH, actor, 3)  # actor at s: forward and backward
    f += mlp_flops(BATCH, actor, 1)  # actor at s': samples only
    f += ENSEMBLE * mlp_flops(BATCH * (1 + 3 * N), critic, 3)  # critics on data + 3N CQL actions
    f += ENSEMBLE * mlp_flops(BATCH, critic, 1)  # target critics on the backup action
    f += ENSEMBLE * mlp_flops(BATCH, critic, 2)  # critics on pi(s) for the actor loss (input grads only)
    return f


def matmul_gflops(seconds: float = 2.0) -> float:
    import torch

    a, b = torch.randn(BATCH * (1 + 3 * N), 512), torch.randn(512, 256)
    for _ in range(3):
        a @ b
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        a @ b
        n += 1
    return 2.0 * a.shape[0] * 512 * 256 * n / (time.perf_counter() - t0) / 1e9


# ---- the three implementations ----------------------------------------------------------------------


def make_ours(device: str, compile_: bool = False, retain_cpu_memory: bool = True, fused_adam: bool = True):
    from dataclasses import asdict

    import torch
    from lerobot.configs import FeatureType, PolicyFeature
    from lerobot.optim import AdamConfig

    from lerobot_histcql.policies.cql.configuration_cql import CQLConfig
    from lerobot_histcql.policies.cql.modeling_cql import CQLPolicy

    cfg = CQLConfig(
        device=device,
        input_features={"observation.state": PolicyFeature(FeatureType.STATE, (OBS,))},
        output_features={"action": PolicyFeature(FeatureType.ACTION, (ACT,))},
        actor_layer_dims=HIDDEN,
        critic_layer_dims=HIDDEN,
        num_random_actions=N,
        retain_cpu_memory=retain_cpu_memory,
    )
    policy = CQLPolicy(cfg).to(device)
    policy.metrics_as_floats = False
    preset = policy.config.get_optimizer_preset()
    opt = (preset if fused_adam else AdamConfig(**asdict(preset))).build(policy.get_optim_params())
    g = torch.Generator(device=device).manual_seed(0)
    batch = {
        "observation.state": torch.randn(BATCH, 2, OBS, device=device, generator=g),
        "observation.state_is_pad": torch.zeros(BATCH, 2, dtype=torch.bool, device=device),
        "action": torch.rand(BATCH, ACT, device=device, generator=g) * 2 - 1,
        "next.reward": -torch.ones(BATCH, device=device),
        "next.done": torch.zeros(BATCH, dtype=torch.bool, device=device),
    }

    def step():
        loss, _ = policy.forward(batch)
        loss.backward()
        opt.step()
        opt.zero_grad(set_to_none=True)
        policy.update()

    if compile_:
        step = torch.compile(step)

    def sync():
        if device.startswith("cuda"):
            torch.cuda.synchronize()

    return step, sync


def make_robomimic(device: str):
    import numpy as np
    import robomimic.utils.obs_utils as obs_utils
    import torch
    from robomimic.algo import algo_factory
    from robomimic.config import config_factory

    config = config_factory("cql")
    with config.values_unlocked():
        config.observation.modalities.obs.low_dim = ["obs"]
        config.algo.actor.layer_dims = HIDDEN
        config.algo.critic.layer_dims = HIDDEN
        config.algo.critic.num_random_actions = N
        config.algo.critic.num_action_samples = 1
    obs_utils.initialize_obs_utils_with_config(config)
    algo = algo_factory(
        config.algo_name, config, obs_key_shapes={"obs": [OBS]}, ac_dim=ACT, device=torch.device(device)
    )
    rng = np.random.default_rng(0)
    batch = {
        "obs": {"obs": torch.tensor(rng.normal(size=(BATCH, OBS)), dtype=torch.float32, device=device)},
        "next_obs": {"obs": torch.tensor(rng.normal(size=(BATCH, OBS)), dtype=torch.float32, device=device)},
        "goal_obs": None,
        "actions": torch.tensor(rng.uniform(-1, 1, size=(BATCH, ACT)), dtype=torch.float32, device=device),
        "rewards": -torch.ones(BATCH, 1, device=device),
        "dones": torch.zeros(BATCH, 1, device=device),
    }

    def step():
        algo.train_on_batch(batch, epoch=0)

    return step, lambda: None


def make_d3rlpy(device: str):
    import d3rlpy
    import numpy as np
    import torch
    from d3rlpy.models.encoders import VectorEncoderFactory

    rng = np.random.default_rng(0)
    enc = VectorEncoderFactory(hidden_units=list(HIDDEN))
    cql = d3rlpy.algos.CQLConfig(
        batch_size=BATCH,
        actor_encoder_factory=enc,
        critic_encoder_factory=enc,
        n_action_samples=N,
        n_critics=ENSEMBLE,
    ).create(device=device if device != "cpu" else False)
    cql.create_impl((OBS,), ACT)
    from d3rlpy.dataset import TransitionMiniBatch
    from d3rlpy.dataset.transition_pickers import Transition

    transitions = [
        Transition(
            observation=rng.normal(size=OBS).astype(np.float32),
            action=rng.uniform(-1, 1, size=ACT).astype(np.float32),
            reward=np.array([-1.0], dtype=np.float32),
            next_observation=rng.normal(size=OBS).astype(np.float32),
            next_action=rng.uniform(-1, 1, size=ACT).astype(np.float32),
            terminal=0.0,
            interval=1,
            rewards_to_go=np.array([[-1.0]], dtype=np.float32),
        )
        for _ in range(BATCH)
    ]
    mb = TransitionMiniBatch.from_transitions(transitions)

    def step():
        cql.update(mb)

    del torch
    return step, lambda: None


# ---- driver -------------------------------------------------------------------------------------------


def worker(impl: str, device: str, compile_: bool, malloc: str, fused_adam: bool = True) -> None:
    """Build one implementation, then time blocks of updates on request (stdin: a count per line)."""
    import torch

    from lerobot_histcql.cpu_memory import retain_freed_cpu_memory

    # Our CQL config applies the retention itself (`retain_cpu_memory`); the others get it on request.
    if malloc == "retain" and impl != "ours":
        retain_freed_cpu_memory()
    torch.manual_seed(0)
    step, sync = {
        "ours": lambda d: make_ours(d, compile_, retain_cpu_memory=malloc == "retain", fused_adam=fused_adam),
        "robomimic": make_robomimic,
        "d3rlpy": make_d3rlpy,
    }[impl](device)
    for _ in range(3):  # warm-up (allocator, compile)
        step()
    sync()
    name = impl + (" (torch.compile)" if compile_ else "")
    if malloc != MALLOC_AS_SHIPPED[impl]:
        name += " (retained memory)" if malloc == "retain" else " (default malloc)"
    if not fused_adam:
        name += " (plain adam)"
    print(json.dumps({"ready": name, "threads": torch.get_num_threads()}), flush=True)
    for line in sys.stdin:
        n = int(line)
        res: dict = {"impl": name, "updates": n}
        with timed_block(res):
            for _ in range(n):
                step()
            sync()
        res["updates_per_s"] = n / res["wall_s"]
        print(json.dumps(res), flush=True)


def _read_json(proc: subprocess.Popen) -> dict:
    """The worker's next JSON line (libraries print their own banners on stdout too)."""
    for line in proc.stdout:
        if line.startswith("{"):
            return json.loads(line)
    raise RuntimeError(f"worker {proc.args} ended without an answer (exit {proc.wait()})")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--worker", choices=["ours", "robomimic", "d3rlpy"], default=None, help=argparse.SUPPRESS)
    p.add_argument("--updates", type=int, default=3, help="updates per timed block")
    p.add_argument(
        "--rounds", type=int, default=6, help="rounds; each times one block of every implementation"
    )
    p.add_argument("--device", default="cpu")
    p.add_argument("--setting", choices=sorted(SETTINGS), default="thesis", help="batch and network sizes")
    p.add_argument("--max-other-cpu", type=float, default=10.0, help="drop blocks with more other load (%%)")
    p.add_argument("--compile", action="store_true", help="also torch.compile our update step")
    p.add_argument("--others", default=None, help="python of a venv with robomimic 0.3.0 and d3rlpy 2.8.1")
    p.add_argument("--malloc", choices=["default", "retain"], default=None, help=argparse.SUPPRESS)
    p.add_argument("--plain-adam", action="store_true", help=argparse.SUPPRESS)
    p.add_argument(
        "--retained-others",
        action="store_true",
        help="also time robomimic and d3rlpy with our CPU memory retention (lerobot_histcql.cpu_memory)",
    )
    args = p.parse_args()
    use_setting(args.setting)
    if args.worker is not None:
        malloc = args.malloc or MALLOC_AS_SHIPPED[args.worker]
        worker(args.worker, args.device, args.compile, malloc, fused_adam=not args.plain_adam)
        return

    # The driver's own matmul probe must not leave OpenMP threads spinning into a worker's block.
    os.environ["OMP_WAIT_POLICY"] = "PASSIVE"
    flops = cql_update_flops()
    jobs = [(sys.executable, "ours", [])]
    if args.device == "cpu":  # how much of our speed is the memory retention
        jobs.append((sys.executable, "ours", ["--malloc", "default"]))
        jobs.append((sys.executable, "ours", ["--plain-adam"]))
    if args.compile:
        jobs.append((sys.executable, "ours", ["--compile"]))
    if args.others:
        jobs += [(args.others, "robomimic", []), (args.others, "d3rlpy", [])]
        if args.retained_others:
            jobs += [(args.others, impl, ["--malloc", "retain"]) for impl in ("robomimic", "d3rlpy")]
    here = Path(__file__).resolve()
    # One persistent process per implementation, each waiting on its stdin while another runs. Blocks
    # are interleaved round by round, so a drift in this shared machine's speed (it changes by 2x
    # within minutes) hits every implementation alike; the per-round ratios are paired comparisons.
    workers = []
    for python, impl, extra in jobs:
        proc = subprocess.Popen(
            [python, str(here), "--worker", impl, "--device", args.device, "--setting", args.setting, *extra],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
            env={
                **{k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"},
                "PYTHONPATH": str(here.parent.parent),
            },
        )
        ready = _read_json(proc)
        workers.append((ready["ready"], proc))
    runs: dict[str, list[dict]] = {name: [] for name, _ in workers}
    rates = []
    try:
        for rnd in range(args.rounds):
            rates.append(matmul_gflops(1.0))
            for name, proc in workers:
                time.sleep(1.0)  # let the previous process's OpenMP threads stop spinning
                proc.stdin.write(f"{args.updates}\n")
                proc.stdin.flush()
                runs[name].append(_read_json(proc))
            print(
                f"round {rnd + 1}: matmul {rates[-1]:.0f} GFLOP/s; "
                + "; ".join(
                    f"{n} {rs[-1]['updates_per_s']:.2f}/s ({rs[-1]['other_cpu_pct']:.0f}% other CPU)"
                    for n, rs in runs.items()
                ),
                flush=True,
            )
    finally:
        for _, proc in workers:
            proc.stdin.close()
            proc.wait(timeout=60)

    rate = statistics.median(rates)
    print(
        f"\none CQL update at the minimal count: {flops / 1e9:.1f} GFLOP; float32 matmul here: "
        f"{rate:.1f} GFLOP/s (median; range {min(rates):.0f}-{max(rates):.0f}) -> floor "
        f"{rate * 1e9 / flops:.2f} updates/s"
    )
    # Blocks during which other processes used more than `--max-other-cpu` percent of a core are left out.
    clean = {n: [r for r in rs if r["other_cpu_pct"] <= args.max_other_cpu] for n, rs in runs.items()}
    print(f"{'implementation':<30}{'updates/s':>10}{'GFLOP/s':>9}{'of matmul':>10}{'clean blocks':>14}")
    med = {}
    for name, rs in clean.items():
        if not rs:
            print(f"{name:<30}{'-':>10}  (no block without other load)")
            continue
        med[name] = statistics.median(r["updates_per_s"] for r in rs)
        g = med[name] * flops / 1e9
        print(f"{name:<30}{med[name]:>10.2f}{g:>9.1f}{g / rate:>10.0%}{len(rs):>9d} of {len(runs[name])}")
    # Diagnostics first, the comparisons the goal names last.
    others = (
        "ours (default malloc)",
        "ours (plain adam)",
        "robomimic (retained memory)",
        "d3rlpy (retained memory)",
    )
    for other in (*others, "robomimic", "d3rlpy"):
        if "ours" in med and other in med:
            paired = [
                a["updates_per_s"] / b["updates_per_s"]
                for a, b in zip(runs["ours"], runs[other], strict=True)
                if max(a["other_cpu_pct"], b["other_cpu_pct"]) <= args.max_other_cpu
            ]
            extra = (
                f"; per-round ratio median {statistics.median(paired):.2f}x over {len(paired)} clean rounds"
                if paired
                else ""
            )
            print(f"ours / {other}: {med['ours'] / med[other]:.2f}x (medians of clean blocks){extra}")


if __name__ == "__main__":
    main()
