"""Convert a robomimic HDF5 file to a LeRobotDataset, push it to the Hugging Face Hub and load it back.

    python examples/convert_and_share.py lift/ph/low_dim_v15.hdf5 --repo-id USER/robomimic_lift_ph \\
        --root datasets/robomimic_lift_ph --push

`lerobot-histcql-convert robomimic` writes the dataset to `--root`; with `--push` LeRobot's own
`push_to_hub` uploads it (log in first with `hf auth login`) and the dataset is loaded back from the
Hub, as anyone else would load it. Offline (`HF_HUB_OFFLINE=1`) nothing is pushed: the script says so
and loads the dataset from `--root`.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

from huggingface_hub import constants
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.utils.constants import DEFAULT_FEATURES

BIN = Path(sys.executable).parent


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("input", type=Path, help="a robomimic low-dim HDF5 file")
    parser.add_argument("--repo-id", required=True, help="USER/NAME on the Hub")
    parser.add_argument("--root", type=Path, required=True, help="folder the dataset is written to")
    parser.add_argument("--push", action="store_true", help="push to the Hub and load it back from there")
    parser.add_argument("--private", action="store_true", help="with --push: a private dataset repo")
    args = parser.parse_args()

    convert = [str(BIN / "lerobot-histcql-convert"), "robomimic", str(args.input), "--repo-id", args.repo_id]
    subprocess.run([*convert, "--root", str(args.root), "--overwrite"], check=True)

    if args.push and constants.HF_HUB_OFFLINE:
        print(f"HF_HUB_OFFLINE=1: not pushing {args.repo_id}; loading it from {args.root}")
    if args.push and not constants.HF_HUB_OFFLINE:
        LeRobotDataset(args.repo_id, root=args.root).push_to_hub(private=args.private)
        print(f"pushed https://huggingface.co/datasets/{args.repo_id}")
        dataset = LeRobotDataset(args.repo_id)  # from the Hub, into LeRobot's cache
    else:
        dataset = LeRobotDataset(args.repo_id, root=args.root)

    meta = dataset.meta
    print(f"{args.repo_id}: {meta.total_episodes} episodes, {meta.total_frames} frames at {meta.fps} fps")
    for key, feature in meta.features.items():
        if key in DEFAULT_FEATURES:  # LeRobot's own bookkeeping: timestamp, indices
            continue
        names = feature.get("names") or []
        shown = ", ".join(map(str, names[:4])) + (", ..." if len(names) > 4 else "")
        print(f"  {key:32s} {feature['dtype']:8s} {tuple(feature['shape'])} {shown}")
    frame = dataset[0]
    print(
        f"first frame: observation.state {frame['observation.state'][:4].tolist()} ..., action {frame['action'].tolist()}"
    )


if __name__ == "__main__":
    main()
