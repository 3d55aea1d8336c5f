"""Train a lerobot-histcql policy from Python with LeRobot's own API, then save it as a checkpoint.

The loop is what `lerobot-train` does, written out: LeRobot's factory builds the policy and its
processors from the dataset's features and statistics, `resolve_delta_timestamps` turns the policy's
history window into `delta_timestamps` for `LeRobotDataset`, and every step is one `forward` (one
scalar loss), one optimizer step and the policy's `update()` (the CQL types' target networks).

    python examples/train_policy.py --repo-id local/open_drawer --root datasets/open_drawer \\
        --policy-type cql_ext --steps 2000 --set actor_layer_dims=[128,128] --set critic_layer_dims=[128,128]

`--set KEY=VALUE` sets any field of the policy config (VALUE is JSON, or a plain string). The
checkpoint in `--out` loads with `--policy.path=OUT` in `lerobot-eval` or `examples/evaluate_checkpoint.py`.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Iterator
from pathlib import Path

import torch
from lerobot.datasets.factory import resolve_delta_timestamps
from lerobot.datasets.lerobot_dataset import LeRobotDataset, LeRobotDatasetMetadata
from lerobot.policies.factory import make_policy, make_policy_config, make_pre_post_processors
from lerobot.utils.import_utils import register_third_party_plugins


def parse_setting(text: str) -> tuple[str, object]:
    key, sep, value = text.partition("=")
    if not sep:
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    try:
        return key, json.loads(value)
    except json.JSONDecodeError:
        return key, value


def endless(loader: torch.utils.data.DataLoader) -> Iterator[dict]:
    """Batches epoch after epoch (reshuffled each time)."""
    while True:
        yield from loader


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repo-id", required=True)
    parser.add_argument("--root", type=Path, required=True, help="folder of the LeRobotDataset")
    parser.add_argument("--policy-type", default="cql_ext", help="bc, bc_rnn, cql, cql_ext or cql_rnn")
    parser.add_argument("--set", type=parse_setting, action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--batch-size", type=int, default=128)
    parser.add_argument("--log-every", type=int, default=100)
    parser.add_argument("--device", default="cpu", help="cpu, cuda or mps")
    parser.add_argument("--out", type=Path, default=Path("outputs/train_policy"))
    args = parser.parse_args()
    register_third_party_plugins()  # as LeRobot's scripts do: registers bc, bc_rnn, cql, cql_ext, cql_rnn
    torch.manual_seed(0)

    meta = LeRobotDatasetMetadata(args.repo_id, root=args.root)
    cfg = make_policy_config(args.policy_type, device=args.device, **dict(args.set))
    policy = make_policy(cfg, ds_meta=meta)  # input/output features from the dataset
    preprocessor, postprocessor = make_pre_post_processors(cfg, dataset_stats=meta.stats)
    delta_timestamps = resolve_delta_timestamps(cfg, meta)  # the policy's history window, in seconds
    dataset = LeRobotDataset(args.repo_id, root=args.root, delta_timestamps=delta_timestamps)
    print(
        f"{args.policy_type}: {meta.total_episodes} episodes, {meta.total_frames} frames; windows {delta_timestamps}"
    )

    loader = torch.utils.data.DataLoader(dataset, batch_size=args.batch_size, shuffle=True, drop_last=False)
    optimizer = cfg.get_optimizer_preset().build(policy.get_optim_params())
    policy.train()
    for step, batch in zip(range(1, args.steps + 1), endless(loader), strict=False):
        loss, _ = policy.forward(preprocessor(batch))
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        policy.update()  # after every optimizer step, as lerobot-train: the CQL types' target-network update
        if step % args.log_every == 0 or step == args.steps:
            print(f"step {step}: loss {loss.item():.4f}", flush=True)

    # The three parts a checkpoint needs: weights + config, and both processor pipelines.
    policy.save_pretrained(args.out)
    preprocessor.save_pretrained(args.out)
    postprocessor.save_pretrained(args.out)
    print(f"saved the checkpoint to {args.out}")


if __name__ == "__main__":
    main()
