"""Evaluate a checkpoint in a gym-grasp task with LeRobot's eval API and write rollout videos.

The same steps as `lerobot-eval --policy.path=CKPT --env.type=grasp --env.task=TASK`, written out:
LeRobot's factories build the env and load the policy with its saved processors; the env config adds
its own processors (they hand the observation's dimension names to the policy, which refuses an env
composed differently from its training data); `eval_policy` runs the episodes and renders the first
`--videos` of them to MP4.

    python examples/evaluate_checkpoint.py --policy-path outputs/train_policy --task OpenDrawer-v0 \\
        --episodes 20 --videos 2 --out outputs/eval

`--obs-types` must list the observation types the training data was converted with (default: the
task's defaults, as `lerobot-histcql-convert teleop` chooses them).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch
from lerobot.configs import PreTrainedConfig
from lerobot.envs.factory import make_env, make_env_config, make_env_pre_post_processors
from lerobot.envs.utils import close_envs
from lerobot.policies.factory import make_policy, make_pre_post_processors
from lerobot.scripts.lerobot_eval import eval_policy
from lerobot.utils.import_utils import register_third_party_plugins


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--policy-path", type=Path, required=True, help="a checkpoint's pretrained_model folder"
    )
    parser.add_argument("--task", default="OpenDrawer-v0")
    parser.add_argument(
        "--obs-types", default=None, help="comma-separated, e.g. handPose,handDofPos,drawerOpening"
    )
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--videos", type=int, default=1, help="episodes rendered to MP4")
    parser.add_argument("--batch-size", type=int, default=5, help="episodes run side by side")
    parser.add_argument("--seed", type=int, default=1000, help="seed of the first episode")
    parser.add_argument("--device", default="cpu", help="cpu, cuda or mps")
    parser.add_argument("--out", type=Path, default=Path("outputs/eval"))
    args = parser.parse_args()
    register_third_party_plugins()  # as LeRobot's scripts do: our policy types and --env.type=grasp

    obs_types = args.obs_types.split(",") if args.obs_types else None
    env_cfg = make_env_config("grasp", task=args.task, obs_types=obs_types)
    policy_cfg = PreTrainedConfig.from_pretrained(args.policy_path)
    policy_cfg.pretrained_path = args.policy_path
    policy_cfg.device = args.device
    policy = make_policy(policy_cfg, env_cfg=env_cfg)  # loads the weights from pretrained_path
    preprocessor, postprocessor = make_pre_post_processors(
        policy_cfg,
        pretrained_path=str(args.policy_path),
        preprocessor_overrides={"device_processor": {"device": args.device}},  # the device saved may differ
    )
    env_preprocessor, env_postprocessor = make_env_pre_post_processors(env_cfg, policy_cfg)

    envs = make_env(env_cfg, n_envs=min(args.batch_size, args.episodes))
    (vec_env,) = envs[env_cfg.type].values()  # one task: one vector env
    with torch.no_grad():
        info = eval_policy(
            vec_env, policy, env_preprocessor, env_postprocessor, preprocessor, postprocessor,
            n_episodes=args.episodes, max_episodes_rendered=args.videos, videos_dir=args.out / "videos",
            start_seed=args.seed,
        )  # fmt: skip
    close_envs(envs)

    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "eval_info.json").write_text(json.dumps(info, indent=2))
    print(
        f"{policy_cfg.type} on {args.task}: success {info['aggregated']['pc_success']:.0f}% over {args.episodes} episodes"
    )
    for path in info.get("video_paths", []):
        print(f"video: {path}")


if __name__ == "__main__":
    main()
