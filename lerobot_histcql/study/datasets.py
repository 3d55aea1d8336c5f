"""Each dataset recorded (or read where it lies) and converted once, whoever asks for it first.

datasets/<demos_id>.hdf5, .json     recorded demos and their DemosRecord (lengths, seeds, SHA-256);
                                    a file given by path is read where it lies (only the .json)
datasets/<dataset_id>/              the LeRobotDataset, `done` inside once converted
"""

from __future__ import annotations

import hashlib
import os
import shutil
from pathlib import Path

from filelock import FileLock

from lerobot_histcql.atomic import atomic_write_json
from lerobot_histcql.study.commands import BIN, convert_command
from lerobot_histcql.study.processes import run_command
from lerobot_histcql.study.records import DONE, write_record
from lerobot_histcql.study.sources import DataSource


def demo_record(hdf5: Path) -> dict:
    """The demos' lengths, episode seeds and a SHA-256 over their arrays (`sha256`).

    The same recording command can record other demos on another CPU: floating point differs there
    in its last bits, and a marginal grasp may then fail or take longer (seen on LiftObject's machine
    demos). Each run keeps the digest of the demos it trained on, so such recordings are told apart.
    """
    import h5py

    digest = hashlib.sha256()

    def add(name: str, node) -> None:
        if isinstance(node, h5py.Dataset):
            digest.update(name.encode())
            digest.update(node[()].tobytes())

    with h5py.File(hdf5, "r") as f:
        demos = sorted((k for k in f["data"] if k.startswith("demo_")), key=lambda k: int(k.split("_")[-1]))
        lengths = [int(f["data"][d].attrs["num_samples"]) for d in demos]
        # gym-grasp demos store their episode seed; robomimic's files do not
        seeds = [int(f["data"][d].attrs["seed"]) if "seed" in f["data"][d].attrs else None for d in demos]
        for d in demos:
            f["data"][d].visititems(lambda name, node, d=d: add(f"{d}/{name}", node))
    return {"lengths": lengths, "seeds": seeds, "sha256": digest.hexdigest()}


def _record_demos(ds: DataSource, datasets: Path, threads: int | None) -> Path:
    """The demos' HDF5 file, recorded first if `ds` records them; their record written once."""
    demos = ds.demos_path(datasets)
    with FileLock(str(datasets / f".{ds.demos_id}.lock")):
        record = datasets / f"{ds.demos_id}.json"
        if not record.is_file():
            args = ds.demo_command(BIN, demos)
            if args is not None:
                run_command(args, datasets / "logs" / f"{ds.demos_id}.log", threads, f"demos {ds.demos_id}")
            write_record(record, demo_record(demos) | {"dataset": ds.to_dict(), "command": args})
    return demos


def prepare_dataset(ds: DataSource, root: Path, threads: int | None = None) -> Path:
    """Record (or read) and convert `ds` once; concurrent callers (other jobs, other machines) wait on a lock."""
    datasets = root / "datasets"
    datasets.mkdir(parents=True, exist_ok=True)
    out = datasets / ds.dataset_id
    with FileLock(str(datasets / f".{ds.dataset_id}.lock")):
        if (out / DONE).is_file():
            return out
        demos = _record_demos(ds, datasets, threads)
        tmp = datasets / f".tmp-{ds.dataset_id}-{os.getpid()}"
        shutil.rmtree(tmp, ignore_errors=True)
        args = convert_command(ds, demos, tmp)
        run_command(args, datasets / "logs" / f"{ds.dataset_id}.log", threads, f"convert {ds.dataset_id}")
        atomic_write_json(tmp / DONE, {"command": args}, indent=None)
        shutil.rmtree(out, ignore_errors=True)  # a folder left by a conversion killed mid-move
        os.replace(tmp, out)  # the whole converted folder at once
    return out
