"""CQL updates per second in the thesis setting: our `cql` policy vs robomimic 0.3.0 vs d3rlpy 2.8.1.

`--algo iql` and `--algo calql` time our `iql` and `calql` in the same settings against d3rlpy's
`IQL` and `CalQL` (and robomimic's `iql`; robomimic has no Cal-QL), each library with its own
defaults for what the setting leaves open (IQL: expectile 0.7, temperature 3.0 ours and d3rlpy's,
robomimic's beta 1.0; Cal-QL: CQL's sample counts, each library's Monte-Carlo floor: ours looks the
return up by frame index, d3rlpy computes it from every transition's rewards-to-go in each update).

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
    .venv/bin/python benchmarks/bench_cql.py --algo iql --others /tmp/bench-venv/bin/python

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
# `image`: one 84x84 RGB camera (and, ours only, a 2-D state: our policies need one low-dim input) through
# our `small` trunk (5x5/2, 3x3/2, 3x3/1 convolutions of 32 channels; keypoints, 64 features) and d3rlpy's
# `PixelEncoderFactory` with the same three convolutions (unpadded) and 64 features; no random crop in
# either; (256, 256) heads on our features (d3rlpy's heads are linear on its encoder's output).
SETTINGS = {"thesis": (256, (256, 512, 256)), "small": (128, (128, 128)), "image": (64, (256, 256))}
IMAGE, IMAGE_STATE = (3, 84, 84), 2
ALGOS = ("cql", "calql", "iql")
ALGO, CAMERA = "cql", False


def use_setting(name: str, algo: str = "cql") -> None:
    """Set the batch size, hidden layers, inputs and algorithm every function below reads."""
    global BATCH, HIDDEN, ALGO, CAMERA
    BATCH, HIDDEN = SETTINGS[name]
    ALGO, CAMERA = algo, name == "image"


# Whether each implementation, as its users run it, keeps freed CPU memory (see lerobot_histcql.cpu_memory).
MALLOC_AS_SHIPPED = {"ours": "retain", "robomimic": "default", "d3rlpy": "default"}
# The algorithms each other library ships (robomimic has no Cal-QL).
OTHERS_ALGOS = {"d3rlpy": ALGOS, "robomimic": ("cql", "iql")}


# ---- measurement helpers ---------------------------------------------------------------------------


def mlp_flops(rows: int, dims: list[int], passes: float) -> float:
    """2 * in * out multiply-adds per row and layer, times `passes` (1 forward, 3 fwd+bwd, 2 fwd+input-grad)."""
    return sum(2.0 * rows * a * b for a, b in zip(dims[:-1], dims[1:], strict=True)) * passes


def update_flops() -> float:
    """Matmul FLOPs of one update of `ALGO` at the minimal count (what any implementation must compute);
    0 for the image setting (not counted)."""
    if CAMERA:
        return 0.0
    actor = [OBS, *HIDDEN, 2 * ACT]
    critic = [OBS + ACT, *HIDDEN, 1]
    f = mlp_flops(BATCH, actor, 3)  # actor at s: forward and backward
    if ALGO == "iql":
        value = [OBS, *HIDDEN, 1]
        f += ENSEMBLE * mlp_flops(BATCH, critic, 3)  # critics on the data action
        f += ENSEMBLE * mlp_flops(BATCH, critic, 1)  # target critics on the data action (V's target, A)
        f += mlp_flops(BATCH, value, 3) + mlp_flops(BATCH, value, 1)  # V at s (trained), V at s' (backup)
        return f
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

    from lerobot_histcql.policies.calql.configuration_calql import CalQLConfig
    from lerobot_histcql.policies.calql.modeling_calql import CalQLPolicy
    from lerobot_histcql.policies.cql.configuration_cql import CQLConfig
    from lerobot_histcql.policies.cql.modeling_cql import CQLPolicy
    from lerobot_histcql.policies.iql.configuration_iql import IQLConfig
    from lerobot_histcql.policies.iql.modeling_iql import IQLPolicy

    config_class, policy_class = {
        "cql": (CQLConfig, CQLPolicy),
        "calql": (CalQLConfig, CalQLPolicy),
        "iql": (IQLConfig, IQLPolicy),
    }[ALGO]
    sizes = {"value_layer_dims": HIDDEN} if ALGO == "iql" else {"num_random_actions": N}
    state_dim = IMAGE_STATE if CAMERA else OBS
    features = {"observation.state": PolicyFeature(FeatureType.STATE, (state_dim,))}
    if CAMERA:
        features["observation.images.front"] = PolicyFeature(FeatureType.VISUAL, IMAGE)
        sizes["vision_crop_fraction"] = 1.0
    cfg = config_class(
        device=device,
        input_features=features,
        output_features={"action": PolicyFeature(FeatureType.ACTION, (ACT,))},
        actor_layer_dims=HIDDEN,
        critic_layer_dims=HIDDEN,
        retain_cpu_memory=retain_cpu_memory,
        **sizes,
    )
    policy = policy_class(cfg).to(device)
    policy.metrics_as_floats = False
    preset = policy.config.get_optimizer_preset()
    opt = (preset if fused_adam else AdamConfig(**asdict(preset))).build(policy.get_optim_params())
    g = torch.Generator(device=device).manual_seed(0)
    batch = {
        "observation.state": torch.randn(BATCH, 2, state_dim, device=device, generator=g),
        "observation.state_is_pad": torch.zeros(BATCH, 2, dtype=torch.bool, device=device),
        "action": torch.rand(BATCH, ACT, device=device, generator=g) * 2 - 1,
        "next.reward": -torch.ones(BATCH, device=device),
        "next.done": torch.zeros(BATCH, dtype=torch.bool, device=device),
    }
    if CAMERA:  # s and s' frames, float in [0, 1] as LeRobot's loader gives them
        batch["observation.images.front"] = torch.rand(BATCH, 2, *IMAGE, device=device, generator=g)
    if ALGO == "calql":  # the Monte-Carlo floor of each frame, looked up by its dataset index
        policy.mc_returns = -10.0 * torch.rand(BATCH, device=device, generator=g)
        batch["index"] = torch.arange(BATCH, device=device)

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

    config = config_factory(ALGO)
    with config.values_unlocked():
        config.observation.modalities.obs.low_dim = ["obs"]
        config.algo.actor.layer_dims = HIDDEN
        config.algo.critic.layer_dims = HIDDEN  # robomimic's IQL builds V with the critics' sizes
        if ALGO == "cql":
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
    from d3rlpy.models.encoders import PixelEncoderFactory, VectorEncoderFactory

    rng = np.random.default_rng(0)
    if CAMERA:
        enc = PixelEncoderFactory(filters=[[32, 5, 2], [32, 3, 2], [32, 3, 1]], feature_size=64)
        obs_shape = IMAGE

        def observation():  # uint8 pixels as float32 (d3rlpy's batch dtype), scaled by 1/255 in the update
            return rng.integers(0, 256, size=IMAGE).astype(np.float32)
    else:
        enc = VectorEncoderFactory(hidden_units=list(HIDDEN))
        obs_shape = (OBS,)

        def observation():
            return rng.normal(size=OBS).astype(np.float32)

    if ALGO == "iql":
        config = d3rlpy.algos.IQLConfig(value_encoder_factory=enc)
    else:
        config = (d3rlpy.algos.CQLConfig if ALGO == "cql" else d3rlpy.algos.CalQLConfig)(n_action_samples=N)
    config.batch_size, config.n_critics = BATCH, ENSEMBLE
    config.actor_encoder_factory = config.critic_encoder_factory = enc
    if CAMERA:
        config.observation_scaler = d3rlpy.preprocessing.PixelObservationScaler()
    algo = config.create(device=device if device != "cpu" else False)
    algo.create_impl(obs_shape, ACT)
    from d3rlpy.dataset import TransitionMiniBatch
    from d3rlpy.dataset.transition_pickers import Transition

    transitions = [
        Transition(
            observation=observation(),
            action=rng.uniform(-1, 1, size=ACT).astype(np.float32),
            reward=np.array([-1.0], dtype=np.float32),
            next_observation=observation(),
            next_action=rng.uniform(-1, 1, size=ACT).astype(np.float32),
            terminal=0.0,
            interval=1,
            rewards_to_go=np.array([[-1.0]], dtype=np.float32),
        )
        for _ in range(BATCH)
    ]
    mb = TransitionMiniBatch.from_transitions(transitions)

    def step():
        algo.update(mb)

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
    p.add_argument("--algo", choices=ALGOS, default="cql", help="the algorithm every implementation runs")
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
    use_setting(args.setting, args.algo)
    if args.worker is not None:
        malloc = args.malloc or MALLOC_AS_SHIPPED[args.worker]
        worker(args.worker, args.device, args.compile, malloc, fused_adam=not args.plain_adam)
        return

    # The driver's own matmul probe must not leave OpenMP threads spinning into a worker's block.
    os.environ["OMP_WAIT_POLICY"] = "PASSIVE"
    flops = update_flops()
    jobs = [(sys.executable, "ours", [])]
    if args.device == "cpu":  # how much of our speed is the memory retention
        jobs.append((sys.executable, "ours", ["--malloc", "default"]))
        jobs.append((sys.executable, "ours", ["--plain-adam"]))
    if args.compile:
        jobs.append((sys.executable, "ours", ["--compile"]))
    if args.others:
        # robomimic's image CQL would be its ResNet-18 VisualCore, not the trunk both others run here
        others = [
            i
            for i in ("robomimic", "d3rlpy")
            if args.algo in OTHERS_ALGOS[i] and not (CAMERA and i == "robomimic")
        ]
        jobs += [(args.others, impl, []) for impl in others]
        if args.retained_others:
            jobs += [(args.others, impl, ["--malloc", "retain"]) for impl in others]
    here = Path(__file__).resolve()
    # One persistent process per implementation, each waiting on its stdin while another runs. Blocks
    # are interleaved round by round, so a drift in this shared machine's speed (it changes by 2x
    # within minutes) hits every implementation alike; the per-round ratios are paired comparisons.
    workers = []
    for python, impl, extra in jobs:
        proc = subprocess.Popen(
            [python, str(here), "--worker", impl, "--device", args.device, "--setting", args.setting]
            + ["--algo", args.algo, *extra],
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
        f"\none {args.algo} update at the minimal count: {flops / 1e9:.1f} GFLOP; float32 matmul here: "
        f"{rate:.1f} GFLOP/s (median; range {min(rates):.0f}-{max(rates):.0f}) -> floor "
        f"{rate * 1e9 / flops:.2f} updates/s"
        if flops
        else f"\nfloat32 matmul here: {rate:.1f} GFLOP/s (no FLOP count for the convolutions of --setting image)"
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
        gflops = f"{g:>9.1f}{g / rate:>10.0%}" if flops else f"{'-':>9}{'-':>10}"
        print(f"{name:<30}{med[name]:>10.2f}{gflops}{len(rs):>9d} of {len(runs[name])}")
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
