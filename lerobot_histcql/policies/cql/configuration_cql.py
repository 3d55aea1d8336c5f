"""Configuration of the `cql` policy type: CQL(H) with robomimic's semantics (see `lerobot_histcql.cql_objective`).

Names follow robomimic's CQL config; defaults are the thesis' Table A.1 for human gym-grasp data, read as
robomimic implements them: "Critic Action Samples 1" is `num_action_samples` (the TD backup), the
log-sum-exp uses `num_random_actions` 10, "Actor Target tau" is robomimic's only `target_tau`, which moves
the critic targets (CQL has no actor target), and the "Actor LR Decay Factor 0.1" has no effect with
robomimic's empty epoch schedule, so there is no scheduler.
"""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.configs import PreTrainedConfig
from lerobot.utils.constants import REWARD

from lerobot_histcql.policies.config import HistcqlConfig

REWARD_SOURCES = ("dataset", "episode_end")
BACKUP_ACTIONS = ("sample", "mean")


@PreTrainedConfig.register_subclass("cql")
@dataclass
class CQLConfig(HistcqlConfig):
    """CQL(H) on the current observation.

    Data window: `observation_delta_indices = [0, 1]` (s and s' for every `observation.*` feature), one
    action and one reward per sample (no action/reward window). The last frame of an episode has s'
    padded: no bootstrap if `next.done`, no TD target at all if `next.truncated` (or if s' is missing
    without a done flag).

    Args:
        actor_layer_dims: actor MLP hidden sizes (Table A.1, human data; machine data used (256, 256)).
        critic_layer_dims: critic MLP hidden sizes (Table A.1).
        critic_ensemble_n: number of critics; the TD target takes their minimum (robomimic: 2).
        actor_lr / critic_lr: Adam learning rates of the two parameter groups (Table A.1).
        entropy_lr / cql_weight_lr: learning rates of log alpha and of log w; None = robomimic's choice
            (the actor's and the critic's learning rate respectively).
        discount: gamma.
        target_tau: soft-update rate of the target critics (Table A.1 "Actor Target tau" 5e-4).
        automatic_entropy_tuning: tune alpha towards `target_entropy` (None = -|A|).
        init_entropy_weight: alpha at the start (robomimic: log alpha = 0), or the fixed alpha.
        bc_start_steps: optimizer steps during which the actor maximises log pi(a_data|s) instead of Q.
        num_action_samples: next actions sampled for the TD backup (max over them per critic if > 1).
        backup_action: the next action the TD target is evaluated at. "sample": a' ~ pi(.|s') (robomimic,
            the thesis); "mean": a' = tanh(mu(s')), the policy's mean action (d3rlpy's CQL default), which
            takes no samples, so it needs `num_action_samples` 1 and `deterministic_backup`.
        num_random_actions: N, the samples per proposal (uniform, pi(s), pi(s')) in the log-sum-exp.
        deterministic_backup: no entropy term in the TD target (robomimic default).
        min_q_weight: scale of the CQL gap.
        target_q_gap: Lagrange threshold; a non-negative value makes the CQL weight a Lagrange multiplier,
            None or negative uses the fixed `cql_weight`.
        cql_weight: the fixed CQL weight when `target_q_gap` is None or negative.
        use_huber: smooth-L1 instead of squared TD error.
        actor_init_std / actor_init_last_fc_weight / actor_std_limits / actor_mean_limits: robomimic's
            Gaussian actor settings (std starts near 0.3, last layer initialised in +-1e-3).
        reward_source: where r and done come from. "dataset": the dataset's `next.reward` / `next.done` /
            `next.truncated` (required: `next.reward`). "episode_end": every episode is a successful
            demonstration that ends at its last frame, as the thesis' teleoperation data did: done and
            r = 0 there, r = -1 everywhere else (the sparse convention of the gym-grasp tasks), for
            datasets recorded without rewards.
        retain_cpu_memory: on a CPU device, make glibc keep freed memory for reuse (see
            `lerobot_histcql.cpu_memory`): the update's large temporaries otherwise page-fault on every
            allocation. It holds the process at its peak heap size.
        flush_denormal: on a CPU device, treat denormal floats (below 1.2e-38) as zero in this process
            (`torch.set_flush_denormal`). Once the critics' values spread out, the log-sum-exp's softmax
            over the sampled actions underflows (exp(-88) and below) and the critics' backward matmuls
            meet denormal inputs, which x86 handles in microcode: a trained CQL-EXT update ran at less than
            half the rate without this (`benchmarks/bench_cpu_preset.py`). Only values below 1.2e-38 change.
    """

    actor_layer_dims: tuple[int, ...] = (256, 512, 256)
    critic_layer_dims: tuple[int, ...] = (256, 512, 256)
    critic_ensemble_n: int = 2
    actor_lr: float = 1e-4
    critic_lr: float = 3e-5
    entropy_lr: float | None = None
    cql_weight_lr: float | None = None
    discount: float = 0.99
    target_tau: float = 5e-4
    automatic_entropy_tuning: bool = True
    target_entropy: float | None = None
    init_entropy_weight: float = 1.0
    bc_start_steps: int = 0
    num_action_samples: int = 1
    backup_action: str = "sample"
    num_random_actions: int = 10
    deterministic_backup: bool = True
    min_q_weight: float = 1.0
    target_q_gap: float | None = 5.0
    cql_weight: float = 1.0
    use_huber: bool = False
    actor_init_std: float = 0.3
    actor_init_last_fc_weight: float | None = 1e-3
    actor_std_limits: tuple[float, float] = (0.007, 7.5)
    actor_mean_limits: tuple[float, float] = (-9.0, 9.0)
    reward_source: str = "dataset"
    retain_cpu_memory: bool = True
    flush_denormal: bool = True

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.num_action_samples < 1 or self.num_random_actions < 1:
            raise ValueError("num_action_samples and num_random_actions must be >= 1")
        if self.backup_action not in BACKUP_ACTIONS:
            raise ValueError(f"backup_action must be one of {BACKUP_ACTIONS}, got {self.backup_action!r}")
        if self.backup_action == "mean" and (self.num_action_samples != 1 or not self.deterministic_backup):
            raise ValueError(
                "backup_action='mean' evaluates the target at one deterministic action: it needs "
                f"num_action_samples=1 (got {self.num_action_samples}) and deterministic_backup=true "
                f"(got {self.deterministic_backup})"
            )
        if self.critic_ensemble_n < 1:
            raise ValueError("critic_ensemble_n must be >= 1")
        if self.reward_source not in REWARD_SOURCES:
            raise ValueError(f"reward_source must be one of {REWARD_SOURCES}, got {self.reward_source!r}")

    def required_dataset_features(self) -> dict[str, str]:
        if self.reward_source == "episode_end":
            return {}
        return {
            REWARD: "rewards; to learn from successful demonstrations without rewards pass "
            "--policy.reward_source=episode_end"
        }

    @property
    def preset_lr(self) -> float:
        return self.actor_lr

    @property
    def observation_delta_indices(self) -> list[int]:
        return [0, 1]
