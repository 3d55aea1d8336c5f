"""The project's commands as subprocesses: output to a log, a failure named with its log's tail."""

from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import sys
from pathlib import Path

THREAD_VARS = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMEXPR_NUM_THREADS")
PR_SET_PDEATHSIG = 1
# Loaded at import: the child of a threaded parent must not take the dynamic loader's lock.
_libc = ctypes.CDLL(None, use_errno=True) if sys.platform.startswith("linux") else None


class StageFailed(RuntimeError):
    """A command of a run failed; the message names the run, the command and its log."""


def _die_with_parent() -> None:
    # A study killed with SIGKILL must not leave a trainer writing into a run folder that the next
    # invocation resumes: Linux delivers SIGKILL to the child when its parent goes away.
    _libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL)


def command_env(threads: int | None) -> dict[str, str]:
    env = dict(os.environ)
    env.setdefault("HF_HUB_OFFLINE", "1")
    env.setdefault("WANDB_MODE", "disabled")
    env.setdefault("TQDM_MININTERVAL", "10")  # the logs keep a few progress lines, not thousands
    if threads:
        env |= dict.fromkeys(THREAD_VARS, str(threads))
    return env


def run_command(args: list[str], log: Path, threads: int | None, what: str) -> None:
    """Run one of the project's commands with its output in `log`; on failure raise naming both."""
    log.parent.mkdir(parents=True, exist_ok=True)
    with log.open("a") as f:
        f.write(f"\n$ {' '.join(args)}\n")
        f.flush()
        proc = subprocess.run(
            args,
            stdout=f,
            stderr=subprocess.STDOUT,
            env=command_env(threads),
            preexec_fn=_die_with_parent if _libc is not None else None,
            check=False,
        )
    if proc.returncode != 0:
        tail = log.read_text(errors="replace").splitlines()[-15:]
        raise StageFailed(
            f"{what}: {Path(args[0]).name} failed (exit {proc.returncode}); log {log}:\n" + "\n".join(tail)
        )
