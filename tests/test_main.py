"""``python -m cobot_design`` (cobot_design/__main__.py): signals at any time of a ``tune``."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests._tiny_tune import tiny_tune

ROOT = Path(__file__).resolve().parents[1]


def _wait_for_the_commands_imports(pid: int, timeout: float = 10.0) -> None:
    """Until ``pid`` has loaded numpy's extension (Linux ``/proc``; elsewhere: return).

    The package's own import does not load numpy; the command line's does, inside the
    handler of ``__main__``. Before, the interpreter may still be initialising itself,
    where CPython ends on a SIGINT with "Fatal Python error: init_sys_streams" (exit 1)
    or by the signal: no code of ours has run yet (5-60 ms after the start when idle,
    so possibly 0.3 s on a loaded machine).
    """
    maps = Path(f"/proc/{pid}/maps")
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            if "_multiarray_umath" in maps.read_text():
                return
        except OSError:  # ended, or no /proc
            return
        time.sleep(0.005)


def _interrupted_tune(tmp_path: Path, t_f: float, sig: int, after: float) -> tuple[int, float]:
    """(exit code, s from the signal to the exit) of a tune signalled ``after`` s in."""
    (tmp_path / "t.toml").write_text(tiny_tune(budget=4, t_f=t_f))
    argv = [sys.executable, "-m", "cobot_design", "tune", "--config", "t.toml", "--out", "out"]
    env = dict(os.environ, PYTHONPATH=str(ROOT))

    def default_signals() -> None:  # as a terminal's Ctrl-C finds them (not inherited)
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)

    proc = subprocess.Popen(
        [*argv, "--no-progress"],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        preexec_fn=default_signals,
    )
    time.sleep(after)
    _wait_for_the_commands_imports(proc.pid)
    assert proc.poll() is None, "the run ended before the signal"
    t0 = time.perf_counter()
    proc.send_signal(sig)
    rc = proc.wait(timeout=60)
    return rc, time.perf_counter() - t0


@pytest.mark.parametrize("after", [0.3, 1.0, 2.0, 3.5])
def test_an_early_ctrl_c_ends_tune_with_130(tmp_path, after):
    """From the imports to the first runs (engine, threads, first blocks): 130 within 2 s,
    the folder without outputs."""
    rc, latency = _interrupted_tune(tmp_path, 300.0, signal.SIGINT, after)
    assert rc == 130 and latency < 2.0, (rc, latency)
    assert not (tmp_path / "out" / "gains.json").exists()


def test_sigterm_ends_a_tune_of_long_runs_within_2_s(tmp_path):
    """1500 s scenarios: 1.1-3.0 s from SIGTERM to exit, 0.1 s of it in the command and
    the rest in the interpreter's finalization, which an interrupted command skips now."""
    rc, latency = _interrupted_tune(tmp_path, 1500.0, signal.SIGTERM, 5.0)
    assert rc == 143 and latency < 2.0
