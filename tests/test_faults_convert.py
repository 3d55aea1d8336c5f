"""`lerobot-histcql-convert` under a full disk (a file-size limit: EFBIG, SIGXFSZ ignored), as a real
process: one line, a non-zero exit, the destination untouched and no staging folder left."""

from __future__ import annotations

import resource
import signal
import subprocess
from pathlib import Path

from hdf5_fixtures import write_teleop_hdf5
from helpers import cli_env, console_script

REPO = "test/convert_full_disk"


def _under_size_limit(limit: int):
    def setup() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return setup


def _convert(demos: Path, root: Path, *extra: str, limit: int | None = None) -> subprocess.CompletedProcess:
    args = [console_script("lerobot-histcql-convert"), "teleop", str(demos), "--repo-id", REPO,
            "--root", str(root), *extra]  # fmt: skip
    return subprocess.run(args, cwd=root.parent, env=cli_env(), capture_output=True, text=True, timeout=300,
                          preexec_fn=_under_size_limit(limit) if limit else None)  # fmt: skip


def test_a_full_disk_while_converting_leaves_the_destination_and_no_staging(tmp_path):
    demos = write_teleop_hdf5(tmp_path / "demos.hdf5")
    root = tmp_path / "dataset"
    assert _convert(demos, root).returncode == 0
    files = {p: p.read_bytes() for p in root.rglob("*") if p.is_file()}
    limit = max(len(b) for b in files.values()) - 1  # the dataset's largest file does not fit
    proc = _convert(write_teleop_hdf5(tmp_path / "other.hdf5", seed=1), root, "--overwrite", limit=limit)
    assert proc.returncode == 2, proc.stderr[-3000:]
    assert "Traceback" not in proc.stderr, proc.stderr[-3000:]
    [line] = [x for x in proc.stderr.splitlines() if "error:" in x]
    assert line.startswith(f"lerobot-histcql-convert: error: {root}: cannot write the dataset"), line
    assert "File too large" in line
    assert {p: p.read_bytes() for p in root.rglob("*") if p.is_file()} == files
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dataset", "demos.hdf5", "other.hdf5"]
