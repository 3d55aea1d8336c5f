"""Shared bits of the benchmarks: other-load measurement, timers, medians, a plain table, the project's CLIs."""

from __future__ import annotations

import contextlib
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

import psutil

BIN = Path(sys.executable).parent


def _our_pids() -> set[int]:
    # Our own worker processes (a DataLoader's) are part of the measurement, not other load.
    return {os.getpid()} | {c.pid for c in psutil.Process().children(recursive=True)}


def other_cpu_percent(interval: float = 0.5) -> float:
    """CPU use of every process but this one and its children during `interval`, in percent of one core."""
    ours = _our_pids()
    procs = [p for p in psutil.process_iter() if p.pid not in ours]
    for p in procs:
        with contextlib.suppress(psutil.Error):
            p.cpu_percent(None)
    time.sleep(interval)
    total = 0.0
    for p in procs:
        with contextlib.suppress(psutil.Error):
            total += p.cpu_percent(None)
    return total


def other_cpu_times() -> dict[int, float]:
    """CPU seconds so far of every process that is not this one or one of its children."""
    ours = _our_pids()
    times = {}
    for p in psutil.process_iter():
        if p.pid in ours:
            continue
        with contextlib.suppress(psutil.Error):
            t = p.cpu_times()
            times[p.pid] = t.user + t.system
    return times


@contextlib.contextmanager
def timed_block(result: dict) -> Iterator[None]:
    """Wall time of the block (`result["wall_s"]`) and the other processes' CPU use during it
    (`result["other_cpu_pct"]`, percent of one core).

    Processes that ended during the block are missed; those that started count with all their time.
    """
    c0, t0 = other_cpu_times(), time.perf_counter()
    yield
    wall = time.perf_counter() - t0
    c1 = other_cpu_times()
    used = sum(t - c0.get(pid, 0.0) for pid, t in c1.items())
    result["wall_s"] = wall
    result["other_cpu_pct"] = 100.0 * used / wall


def timed(fn: Callable[[], object], repeats: int) -> tuple[list[float], float]:
    """Wall times of `repeats` calls of `fn`, and the other processes' CPU use right after."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return times, other_cpu_percent(0.3)


def median(values: list[float]) -> float:
    return statistics.median(values)


def table(rows: list[list[str]], header: list[str]) -> str:
    widths = [max(len(str(x)) for x in col) for col in zip(header, *rows, strict=True)]
    line = lambda cells: "  ".join(str(c).rjust(w) for c, w in zip(cells, widths, strict=True))  # noqa: E731
    return "\n".join([line(header), line(["-" * w for w in widths]), *map(line, rows)])


def run_cli(args: list[str], log: Path | None = None) -> None:
    """Run one of the project's CLIs offline; on failure exit naming it, with its log or output's tail."""
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "WANDB_MODE": "disabled"}
    if log is None:
        proc = subprocess.run(args, env=env, capture_output=True, text=True, check=False)
        detail = proc.stderr[-4000:]
    else:
        log.parent.mkdir(parents=True, exist_ok=True)
        with log.open("w") as f:
            proc = subprocess.run(args, env=env, stdout=f, stderr=subprocess.STDOUT, check=False)
        detail = f"see {log}"
    if proc.returncode != 0:
        raise SystemExit(f"{Path(args[0]).name} failed (exit {proc.returncode}): {detail}")


def make_demo_dataset(
    root: Path,
    repo_id: str,
    task: str,
    demonstrator: str,
    num_demos: int,
    obs_types: Sequence[str] = (),
    log_dir: Path | None = None,
    cameras: Sequence[str] = (),
) -> Path:
    """Scripted demos (seed 0, written to `root`.hdf5, with the frames of `cameras` at 84x84) converted to a
    LeRobotDataset at `root` (the cameras as video features)."""
    demos = root.with_suffix(".hdf5")
    demos.parent.mkdir(parents=True, exist_ok=True)
    demos_log = log_dir / f"{root.name}.log" if log_dir else None
    convert_log = log_dir / f"{root.name}.convert.log" if log_dir else None
    run_cli(
        [
            str(BIN / "lerobot-histcql-demos"),
            *("--task", task, "--demonstrator", demonstrator, "--num-demos", str(num_demos)),
            *("--seed", "0", "--out", str(demos), "--no-progress"),
            *(("--cameras", ",".join(cameras)) if cameras else ()),
        ],
        demos_log,
    )
    run_cli(
        [
            str(BIN / "lerobot-histcql-convert"),
            *("teleop", str(demos), "--repo-id", repo_id, "--root", str(root)),
            *(("--obs-types", ",".join(obs_types)) if obs_types else ()),
        ],
        convert_log,
    )
    return root


# The study's `cpu` preset on OpenDoor's observation widths (state 12, environment 7; action 11), for the
# update-rate benchmarks of the CQL family.
STATE_DIM, ENV_DIM, ACTION_DIM, SEQUENCE_LENGTH = 12, 7, 11, 2


def preset_policy_config(policy_type: str, preset_file: str, device: str = "cpu"):
    """`policy_type`'s config with the policy settings of `lerobot_histcql/presets/<preset_file>` (sequence
    length 2 for the history types) on OpenDoor's widths; and the preset's batch size."""
    import yaml
    from lerobot.configs import FeatureType, PolicyFeature, PreTrainedConfig

    import lerobot_histcql.policies  # noqa: F401  (registers the policy types)
    from lerobot_histcql.presets import PRESET_DIR

    preset = yaml.safe_load((PRESET_DIR / preset_file).read_text())
    kwargs = dict(preset["policy"])
    if policy_type != "cql":
        kwargs["sequence_length"] = SEQUENCE_LENGTH
    cfg = PreTrainedConfig.get_choice_class(policy_type)(
        device=device,
        input_features={
            "observation.state": PolicyFeature(FeatureType.STATE, (STATE_DIM,)),
            "observation.environment_state": PolicyFeature(FeatureType.ENV, (ENV_DIM,)),
        },
        output_features={"action": PolicyFeature(FeatureType.ACTION, (ACTION_DIM,))},
        **kwargs,
    )
    return cfg, preset["batch_size"]


def random_policy_batch(cfg, batch_size: int, seed: int = 0, device: str = "cpu") -> dict:
    """LeRobot's windows for the config's delta indices (a window's length, or none for a single frame),
    random values, no padding."""
    import torch

    g = torch.Generator().manual_seed(seed)
    obs_t, act_t, rew_t = (
        () if d is None else (len(d),)
        for d in (cfg.observation_delta_indices, cfg.action_delta_indices, cfg.reward_delta_indices)
    )
    batch = {
        "observation.state": torch.randn(batch_size, *obs_t, STATE_DIM, generator=g),
        "observation.environment_state": torch.randn(batch_size, *obs_t, ENV_DIM, generator=g),
        "action": torch.rand(batch_size, *act_t, ACTION_DIM, generator=g) * 2 - 1,
        "next.reward": -torch.ones(batch_size, *rew_t),
        "next.done": torch.zeros(batch_size, dtype=torch.bool),
    }
    windows = {"observation.state": obs_t, "observation.environment_state": obs_t, "action": act_t}
    for key, t in (windows | {"next.reward": rew_t}).items():
        if t:
            batch[f"{key}_is_pad"] = torch.zeros(batch_size, *t, dtype=torch.bool)
    return {k: v.to(device) for k, v in batch.items()}


def update_step(policy, optimizer, batch: dict) -> Callable[[], None]:
    """One update as the trainers run it: `forward`, backward, the optimizer's step, `update()`."""

    def update() -> None:
        loss, _ = policy.forward(batch)
        loss.backward()
        optimizer.step()
        optimizer.zero_grad(set_to_none=True)
        policy.update()

    return update
