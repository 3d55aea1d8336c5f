"""Peer row of the study: d3rlpy 2.8.1's CQL, Cal-QL or IQL on one of our converted LeRobotDatasets, our
settings, our protocol.

It answers whether our CQL learns at least as well as an established implementation given the same data,
the same hyperparameters and the same evaluation: the policy settings and batch size of one of our
training presets (`lerobot_histcql/presets/<preset>.yaml` over the `cql` config's defaults), rollouts in
the gym-grasp env that `lerobot-eval --env.type=grasp` builds, through LeRobot's own `rollout`, on the env
seeds our trainer uses for the same run seed (evaluation k from `seed * 10_000 + k * n_episodes`) and,
for the final policy, on those of the study's re-evaluation (`10**9 + 10**6 * seed` onwards).

Settings, ours (`cql_cpu` over `configuration_cql.py`) -> d3rlpy's `CQLConfig`:

    ours                                      d3rlpy 2.8.1
    actor_layer_dims (1024, 1024), ReLU       actor_encoder_factory VectorEncoderFactory([1024, 1024])
    critic_layer_dims (128, 128), ReLU        critic_encoder_factory VectorEncoderFactory([128, 128]), mean Q
    critic_ensemble_n 2                       n_critics 2
    actor_lr 1e-4 / critic_lr 3e-4            actor_learning_rate 1e-4 / critic_learning_rate 3e-4
    entropy_lr None (= actor_lr), alpha 1.0   temp_learning_rate 1e-4, initial_temperature 1.0
    target_entropy None (= -|A|)              fixed -|A|
    cql_weight_lr 3e-5, w starts at 1         alpha_learning_rate 3e-5, initial_alpha 1.0
    target_q_gap 5.0 / min_q_weight 1.0       alpha_threshold 5.0 / conservative_weight 1.0
    num_random_actions 10                     n_action_samples 10
    deterministic_backup, 1 backup sample     soft_q_backup False, max_q_backup False
    discount 0.99 / target_tau 5e-3           gamma 0.99 / tau 5e-3
    batch_size 128, Adam, no clipping         batch_size 128, AdamFactory() (same betas, eps, no decay)
    (x - mean) / (std + 1e-3), stats.json     StandardObservationScaler(stats.json mean, std, eps=1e-3)
    action_bounds [-1, 1] -> [-1, 1]          MinMaxActionScaler(-1, 1) (the identity on these data)

Where d3rlpy's CQL (read in `d3rlpy/algos/qlearning/torch/{cql,sac,ddpg}_impl.py`) differs from ours:
- Backup action: d3rlpy's deterministic backup uses the policy's mean, a' = tanh(mu(s')); ours samples
  a' ~ pi(.|s') (robomimic) unless the preset sets `backup_action: mean`. Both take the minimum over the
  two target critics, no entropy term.
- Log-sum-exp: the same. 10 uniform actions divided by their density 0.5^|A|, 10 pi(.|s) and 10 pi(.|s')
  samples divided by their own densities, all scored at Q(s, .), one logsumexp over the 30, no log(3N)
  offset in either (d3rlpy's docstring writes 1/2N weights; its code does not apply them). Gap minus
  data Q averaged per critic, summed over critics; the multiplier is clamped to [0, 1e6] in both.
- Lagrange term: d3rlpy computes conservative_weight * (gap - threshold), ours min_q_weight * gap -
  target_q_gap: equal at weight 1, the setting here.
- Update order: d3rlpy steps sequentially: the CQL multiplier, then the critics (their loss uses the
  stepped multiplier), then the temperature, then the actor against the stepped critics and temperature.
  Ours computes every part at the parameters before the step and takes one optimizer step.
- Temperature loss: d3rlpy minimises -alpha * (log pi + target_entropy) (its gradient in log alpha is
  scaled by alpha), ours -log alpha * (log pi + target_entropy).
- Actor: d3rlpy's log std is a linear head clamped to [-20, 2], PyTorch's default initialisation; ours is
  robomimic's (std = 0.3 exp(raw) clamped to [0.007, 7.5], mean clamped to +-9, last layer in +-1e-3).
- Sampling: d3rlpy draws transitions uniformly and never the last frame of an episode that ended without
  done (its s' is not in the data); ours draws frames uniformly and masks only that frame's TD error. In
  the study's gym-grasp datasets every episode ends with done, so the two coincide.

Run it with the bench venv's Python (see `bench_cql.py` for its recipe; d3rlpy never goes into .venv),
on a dataset the study converted; our side of the row is the `peer_d3rlpy` study spec (`cql_cpu`, no
warm start, 20,000 updates, the preset's `steps` and this script's default):

    lerobot-histcql-study run peer_d3rlpy --out DIR --jobs 2
    OMP_NUM_THREADS=1 /tmp/bench-venv/bin/python benchmarks/peer_d3rlpy.py \\
        --dataset DIR/datasets/OpenDrawer_human200_demoseed0__obs-630f3c2e --task OpenDrawer-v0 \\
        --seed 0 --out benchmarks/results/peer_d3rlpy/peer_d3rlpy_OpenDrawer_human_seed0.json \\
        --compare DIR/runs/<OpenDrawer ... __cql__seed0-...>/result.json

`--spec SPEC --method NAME` takes the settings of one method of a study spec instead of a preset (the
method's preset, then its overrides, over its policy type's defaults), and its policy type picks d3rlpy's
algorithm: `cql` -> `CQL`, `calql` -> `CalQL`, `iql` -> `IQL` (d3rlpy has no history variants). Cal-QL maps
as CQL does; both floor the values of the policy's actions at the data's discounted return from s (d3rlpy
computes it in every update from each transition's rewards to go, ours once per dataset). IQL maps as:

    ours (`configuration_iql.py`)             d3rlpy 2.8.1's `IQLConfig`
    actor / critic / value_layer_dims, ReLU   actor / critic / value_encoder_factory, VectorEncoderFactory
    actor_lr, critic_lr = value_lr            actor_learning_rate, critic_learning_rate (one optimizer for
                                              the critics and V; a value_lr of its own is refused)
    expectile, temperature, max_weight        expectile, weight_temp, max_weight
    critic_ensemble_n, discount, target_tau   n_critics, gamma, tau
    observation and action scaling            as for CQL

and differs in its actor: d3rlpy's is a Gaussian centred on tanh(mu), its log std a state-independent
parameter clamped to [-5, 2], the data action's log-likelihood that Gaussian's (no tanh Jacobian); ours
is the tanh Gaussian shared with CQL (the log-likelihood through the tanh). Both act with tanh(mu).

    lerobot-histcql-study run iql_calql_human --out DIR --set "methods=[...]"   # our side
    OMP_NUM_THREADS=1 /tmp/bench-venv/bin/python benchmarks/peer_d3rlpy.py --spec iql_calql_human \\
        --method IQL --dataset DIR/datasets/OpenDoor_human200_demoseed0__obs-<hash> --seed S --out <json>

The JSON follows the study's result.json where they overlap (`evaluations`, `max_success`,
`final_periodic_success`, `last_eval`, `seeds`), plus the settings, versions, wall time and updates/s.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path
from typing import Any, NoReturn

REPO = Path(__file__).resolve().parents[1]
# The bench venv reads .venv's site-packages through a .pth file, but Python does not run the .pth files
# found there, so this repo's editable install is missing: put its packages' folders on the path.
for _folder in (REPO, REPO / "envs"):
    if str(_folder) not in sys.path:
        sys.path.insert(0, str(_folder))

import numpy as np  # noqa: E402
import torch  # noqa: E402
import yaml  # noqa: E402
from torch import Tensor, nn  # noqa: E402

PROG = Path(__file__).name
DEFAULT_PRESET = "cql_cpu"
EVAL_BATCH_SIZE = 10  # the study's `evaluation.batch_size`: episodes rolled out side by side
# Our settings that decide the peer's configuration (mapped in `make_peer`, refused in `check_mappable`).
CQL_KEYS = (
    "actor_layer_dims", "critic_layer_dims", "critic_ensemble_n", "actor_lr", "critic_lr", "entropy_lr",
    "cql_weight_lr", "discount", "target_tau", "automatic_entropy_tuning", "target_entropy",
    "init_entropy_weight", "bc_start_steps", "num_action_samples", "backup_action", "num_random_actions",
    "deterministic_backup", "min_q_weight", "target_q_gap", "cql_weight", "use_huber", "reward_source",
    "normalization_std_eps", "action_bounds", "grad_clip_norm", "batch_size",
)  # fmt: skip
IQL_KEYS = (
    "actor_layer_dims", "critic_layer_dims", "value_layer_dims", "critic_ensemble_n", "actor_lr", "critic_lr",
    "value_lr", "discount", "target_tau", "expectile", "temperature", "max_weight", "bc_start_steps",
    "reward_source", "normalization_std_eps", "action_bounds", "grad_clip_norm", "batch_size",
)  # fmt: skip
# Our policy type -> d3rlpy's algorithm of the same objective.
PEER_ALGOS = {"cql": "CQLConfig", "calql": "CalQLConfig", "iql": "IQLConfig"}


def fail(message: str) -> NoReturn:
    print(f"{PROG}: error: {message}", file=sys.stderr)
    sys.exit(2)


# ---- our settings ----------------------------------------------------------------------------------


def read_preset(preset: str) -> dict[str, Any]:
    """One of our training presets (`lerobot_histcql/presets/<preset>.yaml`), parsed."""
    from lerobot_histcql.presets import preset_path

    try:
        return yaml.safe_load(preset_path(preset).read_text()) or {}
    except ValueError as e:
        fail(str(e))


def our_settings(policy_type: str, policy: dict[str, Any], batch_size: Any, source: str) -> dict[str, Any]:
    """The `policy_type` config's defaults with `policy` (field -> value) and the batch size over them."""
    from lerobot.configs import PreTrainedConfig

    import lerobot_histcql.policies  # noqa: F401  (registers the policy types)

    config_class = PreTrainedConfig.get_choice_class(policy_type)
    defaults = {
        f.name: f.default for f in dataclasses.fields(config_class) if f.default is not dataclasses.MISSING
    }
    unknown = set(policy) - set(defaults)
    if unknown:
        fail(f"{source}: policy keys {sorted(unknown)} are not `{policy_type}` config fields")
    if batch_size is None:
        fail(f"{source}: no batch_size")
    return defaults | policy | {"batch_size": int(batch_size)}


def preset_settings(preset: str, data: dict[str, Any]) -> dict[str, Any]:
    """The `cql` config's defaults with the preset's policy settings and batch size over them."""
    return our_settings("cql", data.get("policy") or {}, data.get("batch_size"), f"preset {preset}")


def method_settings(spec: str, method_name: str) -> tuple[str, dict[str, Any], int | None, str]:
    """Policy type, settings and steps of one method of a study spec, as the study passes them to
    `lerobot-histcql-train` (the method's preset, then its overrides), and how messages name them."""
    from lerobot_histcql.study.cli import resolve_spec
    from lerobot_histcql.study.presets import preset_overrides
    from lerobot_histcql.study.spec import SpecError, load_study

    try:
        study = load_study(resolve_spec(spec))
    except SpecError as e:
        fail(str(e))
    method = next((m for m in study.methods if m.name == method_name), None)
    if method is None:
        fail(f"--spec {spec}: no method {method_name!r}; its methods: {[m.name for m in study.methods]}")
    if method.policy not in PEER_ALGOS:
        fail(f"--method {method_name}: policy {method.policy!r}; d3rlpy has only {sorted(PEER_ALGOS)}")
    flags = preset_overrides(method.preset, method.policy, study.presets) | dict(method.overrides)
    policy = {k.removeprefix("policy."): v for k, v in flags.items() if k.startswith("policy.")}
    other = sorted(k for k in flags if not k.startswith("policy.") and k != "batch_size")
    if other:
        fail(f"--method {method_name}: flags {other} have no d3rlpy counterpart here")
    source = f"{spec} method {method_name!r}"
    ours = our_settings(method.policy, policy, flags.get("batch_size"), source)
    return method.policy, ours, study.steps, source


def check_mappable(ours: dict[str, Any], algo: str, source: str) -> None:
    """Refuse settings d3rlpy's algorithm cannot express (the peer would then not train the same method)."""
    unsupported = {
        "bc_start_steps": ours["bc_start_steps"] > 0,
        "grad_clip_norm": bool(ours["grad_clip_norm"]),
        "reward_source": ours["reward_source"] != "dataset",
    }
    if algo == "iql":
        unsupported["value_lr"] = ours["value_lr"] != ours["critic_lr"]  # d3rlpy: one optimizer for Q and V
    else:
        unsupported |= {
            "target_entropy": ours["target_entropy"] is not None,  # d3rlpy fixes it at -|A|
            "num_action_samples": ours["num_action_samples"] != 1,  # d3rlpy's max backup reuses the lse's N
            "use_huber": bool(ours["use_huber"]),
        }
    bad = [k for k, v in unsupported.items() if v]
    if bad:
        fail(
            f"{source}: d3rlpy's {PEER_ALGOS[algo].removesuffix('Config')} has no equivalent of "
            + ", ".join(f"{k}={ours[k]!r}" for k in bad)
        )


# ---- the dataset -----------------------------------------------------------------------------------


@dataclasses.dataclass
class Transitions:
    """One converted dataset as d3rlpy reads it, plus what the evaluation needs to rebuild its env."""

    observations: np.ndarray  # [N, D]: the policy's features concatenated in its order
    actions: np.ndarray  # [N, A], as stored
    rewards: np.ndarray  # [N] next.reward
    terminals: np.ndarray  # [N] 1 where next.done
    timeouts: np.ndarray  # [N] 1 at the last frame of an episode that ended without done
    observation_keys: list[str]
    feature_names: dict[str, list[str]]  # per observation key, the dataset's dimension names
    obs_mean: np.ndarray
    obs_std: np.ndarray
    action_min: np.ndarray
    action_max: np.ndarray
    task: str | None  # the env the dataset was recorded in, where its meta says
    n_episodes: int


def policy_observation_keys(features: dict[str, dict]) -> list[str]:
    """The observation features our policies read, in the order they concatenate them: `make_policy`'s
    input features (the dataset's feature order) that are low-dimensional (STATE or ENV)."""
    from lerobot.configs import FeatureType
    from lerobot.utils.feature_utils import dataset_to_policy_features

    from lerobot_histcql.policies.config import LOW_DIM_TYPES

    policy_features = dataset_to_policy_features(features)
    inputs = {k: ft for k, ft in policy_features.items() if ft.type is not FeatureType.ACTION}
    return [k for k, ft in inputs.items() if ft.type in LOW_DIM_TYPES]


def _column(table, key: str, n: int) -> np.ndarray:
    """A column as [n, dim] (list columns) or [n, 1] (scalars stored as such)."""
    values = table.column(key).to_numpy(zero_copy_only=False)
    if values.dtype == object:
        values = np.stack(values)
    return np.asarray(values).reshape(n, -1)


def read_dataset(root: Path) -> Transitions:
    import pyarrow as pa
    import pyarrow.parquet as pq

    from lerobot_histcql.feature_names import names_list

    info_file = root / "meta" / "info.json"
    if not root.is_dir():
        fail(f"--dataset {root}: no such folder")
    if not info_file.is_file():
        fail(f"--dataset {root}: no meta/info.json (not a LeRobotDataset)")
    info = json.loads(info_file.read_text())
    features = info.get("features", {})
    for key in ("action", "next.reward", "next.done", "episode_index", "index"):
        if key not in features:
            fail(f"{info_file}: no feature '{key}'")
    keys = policy_observation_keys(features)
    if not keys:
        fail(f"{info_file}: no low-dimensional observation.* feature")
    stats_file = root / "meta" / "stats.json"
    if not stats_file.is_file():
        fail(f"--dataset {root}: no meta/stats.json")
    stats = json.loads(stats_file.read_text())
    missing = [k for k in [*keys, "action"] if k not in stats]
    if missing:
        fail(f"{stats_file}: no statistics of {missing}")
    source_file = root / "meta" / "source.json"  # the converter's record of where the data came from
    env_args = json.loads(source_file.read_text()).get("env_args", {}) if source_file.is_file() else {}
    if env_args and env_args.get("env_type") != "gym_grasp":
        fail(
            f"{source_file}: recorded in {env_args.get('env_name')!r}, not gym-grasp (the only env evaluated here)"
        )
    files = sorted((root / "data").glob("**/*.parquet"))
    if not files:
        fail(f"--dataset {root}: no parquet files under data/")

    table = pa.concat_tables([pq.read_table(f) for f in files])
    table = table.sort_by("index")
    n = table.num_rows
    episode = _column(table, "episode_index", n)[:, 0]
    if np.any(np.diff(episode) < 0):
        fail(f"{root}/data: frames of an episode are not contiguous in index order")
    done = _column(table, "next.done", n)[:, 0].astype(bool)
    last = np.append(episode[1:] != episode[:-1], True)
    early = np.flatnonzero(done & ~last)
    if early.size:
        # d3rlpy would end the episode there, our trainer keeps going: the two would not see the same data.
        fail(f"{root}/data: next.done before the last frame of episode {int(episode[early[0]])}")

    return Transitions(
        observations=np.concatenate([_column(table, k, n) for k in keys], axis=1).astype(np.float32),
        actions=_column(table, "action", n).astype(np.float32),
        rewards=_column(table, "next.reward", n)[:, 0].astype(np.float32),
        terminals=done.astype(np.float32),
        timeouts=(last & ~done).astype(np.float32),
        observation_keys=keys,
        feature_names={k: names_list(features[k].get("names"), int(features[k]["shape"][-1])) for k in keys},
        obs_mean=np.concatenate([np.asarray(stats[k]["mean"], np.float32).reshape(-1) for k in keys]),
        obs_std=np.concatenate([np.asarray(stats[k]["std"], np.float32).reshape(-1) for k in keys]),
        action_min=np.asarray(stats["action"]["min"], np.float32).reshape(-1),
        action_max=np.asarray(stats["action"]["max"], np.float32).reshape(-1),
        task=env_args.get("env_name") or env_args.get("task"),
        n_episodes=int(last.sum()),
    )


def grasp_env_config(data: Transitions, task: str):
    """The `grasp` env config whose observation is composed as the dataset's (as the study passes
    `--env.obs_types`): the observation types in the order the dataset names its dimensions."""
    from lerobot_histcql.envs.grasp import GraspEnvConfig

    obs_types = list(
        dict.fromkeys(name.split(".")[0] for k in data.observation_keys for name in data.feature_names[k])
    )
    try:
        env_cfg = GraspEnvConfig(task=task, obs_types=obs_types)
    except ValueError as e:
        fail(f"--task {task}: {e}")
    if env_cfg.feature_names != data.feature_names:
        fail(
            f"the {task} env composed of {obs_types} names its observation {env_cfg.feature_names}, the "
            f"dataset {data.feature_names}"
        )
    return env_cfg


# ---- d3rlpy's algorithm ----------------------------------------------------------------------------


def make_peer(algo: str, ours: dict[str, Any], data: Transitions, device: str):
    """d3rlpy's CQL, CalQL or IQL with our settings (the tables in the module docstring)."""
    import d3rlpy
    from d3rlpy.models.encoders import VectorEncoderFactory
    from d3rlpy.models.q_functions import MeanQFunctionFactory
    from d3rlpy.preprocessing import MinMaxActionScaler, StandardObservationScaler

    bounds = ours["action_bounds"]
    a_dim = data.actions.shape[1]
    # Our MIN_MAX maps action_bounds (or, without bounds, the dataset's min/max) to [-1, 1].
    a_min = np.full(a_dim, bounds[0], np.float32) if bounds is not None else data.action_min
    a_max = np.full(a_dim, bounds[1], np.float32) if bounds is not None else data.action_max
    scalers = {
        "observation_scaler": StandardObservationScaler(
            mean=data.obs_mean, std=data.obs_std, eps=ours["normalization_std_eps"]
        ),
        "action_scaler": MinMaxActionScaler(minimum=a_min, maximum=a_max),
    }
    if algo == "iql":
        return d3rlpy.algos.IQLConfig(
            actor_learning_rate=ours["actor_lr"],
            critic_learning_rate=ours["critic_lr"],
            actor_encoder_factory=VectorEncoderFactory(hidden_units=list(ours["actor_layer_dims"])),
            critic_encoder_factory=VectorEncoderFactory(hidden_units=list(ours["critic_layer_dims"])),
            value_encoder_factory=VectorEncoderFactory(hidden_units=list(ours["value_layer_dims"])),
            batch_size=ours["batch_size"],
            gamma=ours["discount"],
            tau=ours["target_tau"],
            n_critics=ours["critic_ensemble_n"],
            expectile=ours["expectile"],
            weight_temp=ours["temperature"],
            max_weight=ours["max_weight"],
            **scalers,
        ).create(device=device)

    lagrange = ours["target_q_gap"] is not None and ours["target_q_gap"] >= 0
    config = getattr(d3rlpy.algos, PEER_ALGOS[algo])(
        actor_learning_rate=ours["actor_lr"],
        critic_learning_rate=ours["critic_lr"],
        temp_learning_rate=(
            (ours["entropy_lr"] if ours["entropy_lr"] is not None else ours["actor_lr"])
            if ours["automatic_entropy_tuning"]
            else 0.0
        ),
        alpha_learning_rate=(
            (ours["cql_weight_lr"] if ours["cql_weight_lr"] is not None else ours["critic_lr"])
            if lagrange
            else 0.0
        ),
        actor_encoder_factory=VectorEncoderFactory(hidden_units=list(ours["actor_layer_dims"])),
        critic_encoder_factory=VectorEncoderFactory(hidden_units=list(ours["critic_layer_dims"])),
        q_func_factory=MeanQFunctionFactory(),
        batch_size=ours["batch_size"],
        gamma=ours["discount"],
        tau=ours["target_tau"],
        n_critics=ours["critic_ensemble_n"],
        initial_temperature=ours["init_entropy_weight"],
        initial_alpha=1.0 if lagrange else ours["cql_weight"],
        alpha_threshold=ours["target_q_gap"] if lagrange else 0.0,
        conservative_weight=ours["min_q_weight"],
        n_action_samples=ours["num_random_actions"],
        soft_q_backup=not ours["deterministic_backup"],
        max_q_backup=False,
        **scalers,
    )
    return config.create(device=device)


def mdp_dataset(data: Transitions):
    import d3rlpy

    return d3rlpy.dataset.MDPDataset(
        observations=data.observations,
        actions=data.actions,
        rewards=data.rewards,
        terminals=data.terminals,
        timeouts=data.timeouts,
        action_space=d3rlpy.ActionSpace.CONTINUOUS,
        action_size=data.actions.shape[1],
    )


# ---- evaluation ------------------------------------------------------------------------------------


class D3rlpyRolloutPolicy(nn.Module):
    """What LeRobot's `rollout` needs of a policy (`reset`, `select_action`), acting with d3rlpy's
    deterministic `predict` on the observation features concatenated in our policies' order."""

    def __init__(self, algo, observation_keys: list[str]) -> None:
        super().__init__()
        self.algo = algo
        self.observation_keys = observation_keys

    def reset(self) -> None:
        pass

    def observation_vector(self, batch: dict[str, Tensor]) -> np.ndarray:
        """The raw (unscaled) vector d3rlpy receives; its observation scaler normalises it."""
        return torch.cat([batch[k] for k in self.observation_keys], dim=-1).cpu().numpy().astype(np.float32)

    @torch.no_grad()
    def select_action(self, batch: dict[str, Tensor]) -> Tensor:
        return torch.from_numpy(self.algo.predict(self.observation_vector(batch))).float()


def evaluate(policy: D3rlpyRolloutPolicy, env_cfg, n_episodes: int, start_seed: int) -> dict:
    """Success rate over `n_episodes` episodes seeded start_seed, start_seed + 1, ... as LeRobot's
    `eval_policy` counts it: an episode succeeds if `is_success` is set up to its first done."""
    import einops
    from lerobot.envs import close_envs, make_env, make_env_pre_post_processors
    from lerobot.processor import (
        PolicyProcessorPipeline,
        policy_action_to_transition,
        transition_to_policy_action,
    )
    from lerobot.scripts import lerobot_eval

    batch_size = min(EVAL_BATCH_SIZE, n_episodes)
    env_pre, env_post = make_env_pre_post_processors(env_cfg=env_cfg, policy_cfg=None)
    # d3rlpy scales observations and actions itself: the policy-side pipelines pass everything through.
    pre = PolicyProcessorPipeline(steps=[])
    post = PolicyProcessorPipeline(
        steps=[], to_transition=policy_action_to_transition, to_output=transition_to_policy_action
    )
    envs = make_env(env_cfg, n_envs=batch_size, use_async_envs=False)
    env = next(iter(next(iter(envs.values())).values()))
    successes: list[bool] = []
    returns: list[float] = []
    try:
        for first in range(start_seed, start_seed + n_episodes, batch_size):
            seeds = list(range(first, first + batch_size))
            data = lerobot_eval.rollout(env, policy, env_pre, env_post, pre, post, seeds=seeds)
            # eval_policy's count: what happened up to one step past each episode's first done
            n_steps = data["done"].shape[1]
            done_indices = torch.argmax(data["done"].to(int), dim=1)
            mask = torch.arange(n_steps) <= einops.repeat(done_indices + 1, "b -> b s", s=n_steps)
            successes += einops.reduce(data["success"] * mask.int(), "b n -> b", "any").tolist()
            returns += einops.reduce(data["reward"] * mask.int(), "b n -> b", "sum").tolist()
    finally:
        close_envs(envs)
    successes, returns = successes[:n_episodes], returns[:n_episodes]
    return {
        "success_rate": sum(successes) / n_episodes,
        "successes": int(sum(successes)),
        "avg_sum_reward": float(np.mean(returns)),
        "n_episodes": n_episodes,
        "start_seed": start_seed,
    }


# ---- the run ---------------------------------------------------------------------------------------


def read_ours(path: Path) -> dict:
    try:
        ours = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        fail(f"--compare {path}: cannot read it as JSON ({e})")
    if not isinstance(ours, dict) or "max_success" not in ours:
        fail(f"--compare {path}: no 'max_success' (not a study run's result.json)")
    return ours


def compare_table(ours: dict, peer: dict) -> str:
    def final(res: dict) -> str:
        last = res.get("last_eval") or {}
        if last.get("success_rate") is None:
            return "-"
        return f"{last['success_rate']:.2f} ({last.get('successes')}/{last.get('n_episodes')})"

    rows = [
        ("max success (periodic)", _fmt(ours.get("max_success")), _fmt(peer["max_success"])),
        ("final success (re-eval)", final(ours), final(peer)),
    ]
    lines = [f"{'':26}{'ours':>18}{'d3rlpy':>18}"] + [f"{a:26}{b:>18}{c:>18}" for a, b, c in rows]
    # Same protocol: the same evaluation steps and env seeds, and the same final re-evaluation seeds.
    ours_plan = [
        (e.get("step"), e.get("start_seed"), e.get("n_episodes")) for e in ours.get("evaluations", [])
    ]
    peer_plan = [(e["step"], e["start_seed"], e["n_episodes"]) for e in peer["evaluations"]]
    ours_last, peer_last = ours.get("last_eval") or {}, peer["last_eval"]
    ours_final = (ours_last.get("start_seed"), ours_last.get("n_episodes"))
    peer_final = (peer_last["start_seed"], peer_last["n_episodes"])
    if ours_plan != peer_plan or ours_final != peer_final:
        lines.append(
            f"note: not the same protocol: (step, first seed, episodes) ours {ours_plan}, final {ours_final}; "
            f"d3rlpy {peer_plan}, final {peer_final}"
        )
    return "\n".join(lines)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument(
        "--dataset", type=Path, required=True, help="a converted LeRobotDataset folder (read only)"
    )
    p.add_argument("--task", help="gym-grasp task, e.g. OpenDoor-v0 (default: the one the dataset records)")
    p.add_argument(
        "--seed", type=int, default=0, help="run seed: d3rlpy's RNGs and the evaluations' env seeds"
    )
    p.add_argument("--steps", type=int, help="updates (default: the preset's `steps`)")
    p.add_argument("--eval-every", type=int, default=2_000, help="0: no periodic evaluations")
    p.add_argument("--eval-episodes", type=int, default=20)
    p.add_argument("--final-episodes", type=int, default=100)
    p.add_argument("--preset", default=DEFAULT_PRESET, help="our training preset whose settings to map")
    p.add_argument("--spec", help="a study spec (name or file) whose --method's settings to map instead")
    p.add_argument("--method", help="the method of --spec (its name); its policy type picks the algorithm")
    p.add_argument("--device", default="cpu", help="cpu or cuda[:N]")
    p.add_argument("--out", type=Path, required=True, help="result JSON")
    p.add_argument("--compare", type=Path, help="our run's result.json: print ours vs d3rlpy at the end")
    args = p.parse_args(argv)
    for name in ("steps", "eval_episodes", "final_episodes"):
        if getattr(args, name) is not None and getattr(args, name) < 1:
            p.error(f"--{name.replace('_', '-')} must be >= 1")
    if args.eval_every < 0:
        p.error("--eval-every must be >= 0")
    if (args.spec is None) != (args.method is None):
        p.error("--spec and --method go together")
    return args


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    try:
        import d3rlpy
    except ImportError:
        fail("d3rlpy is not importable: run this with /tmp/bench-venv/bin/python (recipe in bench_cql.py)")
    from tqdm import tqdm

    from lerobot_histcql.atomic import atomic_write_json
    from lerobot_histcql.study.spec import EvalSpec
    from lerobot_histcql.study.stats import wilson_interval
    from lerobot_histcql.training.evaluation import evaluation_start_seed
    from lerobot_histcql.training.fast_train import is_due

    def evaluates(step: int) -> bool:
        """Our trainer's `--env_eval_freq` schedule: every `--eval-every` steps and at the end."""
        return args.eval_every > 0 and is_due(step, args.eval_every, args.steps)

    ours_result = read_ours(args.compare) if args.compare else None
    data = read_dataset(args.dataset)
    task = args.task or data.task
    if task is None:
        fail(f"--dataset {args.dataset}: its meta records no task: pass --task")
    if data.task is not None and task != data.task:
        fail(f"--task {task}: the dataset was recorded in {data.task} ({args.dataset}/meta/source.json)")
    env_cfg = grasp_env_config(data, task)
    if args.spec is not None:
        algo, ours, steps, source = method_settings(args.spec, args.method)
    else:
        preset = read_preset(args.preset)
        algo, ours, steps, source = (
            "cql",
            preset_settings(args.preset, preset),
            preset.get("steps"),
            args.preset,
        )
    check_mappable(ours, algo, source)
    if args.steps is None:
        if not steps:
            fail(f"{source}: no steps: pass --steps")
        args.steps = int(steps)
    name = f"d3rlpy {PEER_ALGOS[algo].removesuffix('Config')}"
    final_seed = EvalSpec().final_seed(args.seed)
    args.out.parent.mkdir(parents=True, exist_ok=True)

    start = time.perf_counter()
    d3rlpy.seed(args.seed)
    dataset = mdp_dataset(data)
    peer = make_peer(algo, ours, data, args.device)
    peer.build_with_dataset(dataset)
    policy = D3rlpyRolloutPolicy(peer, data.observation_keys)

    evaluations: list[dict] = []
    training: list[dict] = []
    window: dict[str, list[float]] = {}
    train_s = 0.0
    progress = tqdm(range(1, args.steps + 1), desc=name, unit="update", dynamic_ncols=True)
    for step in progress:
        t0 = time.perf_counter()
        losses = peer.update(dataset.sample_transition_batch(peer.config.batch_size))
        train_s += time.perf_counter() - t0
        for k, v in losses.items():
            window.setdefault(k, []).append(float(v))
        if step % 50 == 0:
            progress.set_postfix(ups=f"{step / train_s:.1f}", critic=f"{losses['critic_loss']:.3g}")
        if evaluates(step):
            training.append({"step": step} | {k: float(np.mean(v)) for k, v in window.items()})
            window = {}
            first_seed = evaluation_start_seed(args.seed, len(evaluations), args.eval_episodes)
            ev = evaluate(policy, env_cfg, args.eval_episodes, first_seed)
            evaluations.append(
                {"step": step} | {k: ev[k] for k in ("success_rate", "n_episodes", "start_seed")}
            )
            progress.write(
                f"step {step}: success {ev['success_rate']:.2f} over {ev['n_episodes']} episodes from seed "
                f"{ev['start_seed']} (max {max(e['success_rate'] for e in evaluations):.2f})"
            )
    progress.close()

    final = evaluate(policy, env_cfg, args.final_episodes, final_seed)
    low, high = wilson_interval(final["successes"], final["n_episodes"])
    rates = [e["success_rate"] for e in evaluations]
    result = {
        "implementation": f"{name} ({d3rlpy.__version__})",
        "dataset": str(args.dataset.resolve()),
        "task": task,
        "evaluations": evaluations,
        "max_success": max(rates) if rates else None,
        "final_periodic_success": rates[-1] if rates else None,
        "last_eval": {k: final[k] for k in ("success_rate", "successes", "n_episodes", "start_seed")}
        | {"wilson95": [low, high]},
        "seeds": {
            "train": args.seed,
            "final_eval_start_seed": final_seed,
            "final_eval_episodes": args.final_episodes,
            "periodic_eval_start_seeds": [e["start_seed"] for e in evaluations],
        },
        "training": training,
        "settings": {
            "source": source,
            "policy_type": algo,
            "ours": {k: ours[k] for k in (IQL_KEYS if algo == "iql" else CQL_KEYS)},
            "d3rlpy": json.loads(peer.config.serialize()),
            "steps": args.steps,
            "eval_every": args.eval_every,
            "eval_episodes": args.eval_episodes,
            "observation_keys": data.observation_keys,
            "obs_types": env_cfg.obs_types,
            "frames": int(len(data.observations)),
            "episodes": data.n_episodes,
        },
        "versions": {"d3rlpy": d3rlpy.__version__, "torch": torch.__version__, "numpy": np.__version__},
        "device": args.device,
        "torch_threads": torch.get_num_threads(),
        "wall_s": time.perf_counter() - start,
        "train_s": train_s,
        "updates_per_s": args.steps / train_s,
        "command": [sys.executable, *sys.argv],
    }
    if ours_result is not None:
        result["compare"] = {
            "result_json": str(args.compare.resolve()),
            "max_success": ours_result.get("max_success"),
            "final_success": (ours_result.get("last_eval") or {}).get("success_rate"),
        }
    atomic_write_json(args.out, result)
    print(
        f"{name}: max success {_fmt(result['max_success'])}, final {final['success_rate']:.2f} "
        f"({final['successes']}/{final['n_episodes']} from seed {final_seed}), "
        f"{result['updates_per_s']:.1f} updates/s, wall {result['wall_s']:.0f} s -> {args.out}"
    )
    if ours_result is not None:
        print(compare_table(ours_result, result))


def _fmt(x: float | None) -> str:
    return "-" if x is None else f"{x:.2f}"


if __name__ == "__main__":
    main()
