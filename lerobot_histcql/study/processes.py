"""The project's commands as subprocesses: output to a log, a failure named with its log's tail.

Under `stop_on_signals()`, SIGINT or SIGTERM to the study is passed on to the commands running (each
in its own session, so a terminal's Ctrl-C reaches them once, through here): the trainer saves a
checkpoint of its current step and exits, no further command starts, and every run ends with
`StudyInterrupted`; running the study again continues each run from its checkpoint.
"""

from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

THREAD_VARS = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMEXPR_NUM_THREADS")
PR_SET_PDEATHSIG = 1
# Loaded at import: the child of a threaded parent must not take the dynamic loader's lock.
_libc = ctypes.CDLL(None, use_errno=True) if sys.platform.startswith("linux") else None


class StageFailed(RuntimeError):
    """A command of a run failed; the message names the run, the command and its log."""


class StudyInterrupted(RuntimeError):
    """The study was stopped by a signal; `exit_code` is the shell's `128 + signal number`."""

    def __init__(self, signum: int) -> None:
        self.signum = signum
        super().__init__(f"interrupted by {signal.Signals(signum).name}")

    @property
    def exit_code(self) -> int:
        return 128 + self.signum


class _Running:
    """The commands running now, and the signal that stopped the study (None while it goes on)."""

    def __init__(self) -> None:
        self.lock = threading.RLock()  # the handler may run in a thread holding it
        self.procs: set[subprocess.Popen] = set()
        self.signum: int | None = None

    def stop(self, signum: int, frame: object = None) -> None:
        if self.signum is not None:  # a second signal: stop now (the commands die with the study)
            signal.signal(signum, signal.SIG_DFL)
            os.kill(os.getpid(), signum)
            return
        self.signum = signum
        with self.lock:
            for proc in self.procs:
                proc.send_signal(signum)

    def raise_if_stopped(self) -> None:
        if self.signum is not None:
            raise StudyInterrupted(self.signum)


RUNNING = _Running()


@contextmanager
def stop_on_signals() -> Iterator[_Running]:
    """SIGINT / SIGTERM stop the study's commands cleanly (see the module doc); main thread only."""
    RUNNING.signum = None
    in_main = threading.current_thread() is threading.main_thread()
    stop_signals = (signal.SIGINT, signal.SIGTERM) if in_main else ()
    previous = {s: signal.signal(s, RUNNING.stop) for s in stop_signals}
    try:
        yield RUNNING
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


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
        with RUNNING.lock:
            RUNNING.raise_if_stopped()  # no command starts once the study is stopping
            proc = subprocess.Popen(
                args,
                stdout=f,
                stderr=subprocess.STDOUT,
                env=command_env(threads),
                preexec_fn=_die_with_parent if _libc is not None else None,
                start_new_session=True,  # a terminal's Ctrl-C reaches it through `RUNNING.stop` only
            )
            RUNNING.procs.add(proc)
        try:
            proc.wait()
        finally:
            with RUNNING.lock:
                RUNNING.procs.discard(proc)
    if proc.returncode != 0:
        RUNNING.raise_if_stopped()  # it stopped because the study passed the signal on
        tail = log.read_text(errors="replace").splitlines()[-15:]
        raise StageFailed(
            f"{what}: {Path(args[0]).name} failed (exit {proc.returncode}); log {log}:\n" + "\n".join(tail)
        )
