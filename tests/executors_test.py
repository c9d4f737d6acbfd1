"""Tests of fosp_utils.executors and the CLI's process life: orphans, signals, interrupts.

The CLI runs in a child process with long toy jobs; its pool workers are
found in /proc by parent pid, so nothing here reads a pool's private state.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fosp_utils import executors, experiment, store
from fosp_utils.moga import GASettings

ROOT = Path(__file__).resolve().parent.parent
TIMEOUT = 120

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")


def _children(pid):
    kids = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            fields = Path(f"/proc/{d}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid and fields[0] != "Z":
            kids.append(int(d))
    return kids


def _alive(pid):
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _start_cli(out, *extra):
    # Long enough jobs that workers are busy when the signal arrives.
    args = [sys.executable, "-m", "fosp_utils", "sweep", "--objective", "toy", "--chi", "0.4",
            "1.2", "--seeds", "30", "--pop", "200", "--gens", "40", "--workers", "2",
            "--no-progress", "--out", str(out), *extra]
    return subprocess.Popen(args, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


def _wait_for(cond, timeout=TIMEOUT):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        v = cond()
        if v:
            return v
        time.sleep(0.1)
    raise AssertionError("timed out")


def _workers(pid):
    # The pool's workers (spawn) and multiprocessing's resource tracker.
    return _wait_for(lambda: (k := _children(pid)) and len(k) >= 2 and k)


@pytest.mark.slow
def test_workers_exit_when_the_cli_is_killed(tmp_path):
    proc = _start_cli(tmp_path)
    try:
        kids = _workers(proc.pid)
        time.sleep(1.0)  # let the workers start computing
        proc.send_signal(signal.SIGKILL)
        proc.wait(TIMEOUT)
        _wait_for(lambda: not any(_alive(k) for k in kids), timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()


@pytest.mark.slow
@pytest.mark.parametrize(("sig", "status"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_signal_ends_the_sweep_with_finished_jobs_saved(tmp_path, sig, status):
    proc = _start_cli(tmp_path)
    kids = _workers(proc.pid)
    _wait_for(lambda: list(tmp_path.rglob("chi*_seed*.json")))  # some jobs finished
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=TIMEOUT)
    assert proc.returncode == status, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "interrupted by " + sig.name in lines[0], err
    assert "Traceback" not in err
    _wait_for(lambda: not any(_alive(k) for k in kids), timeout=20)
    files = list(tmp_path.rglob("chi*_seed*.json"))
    assert files and not list(tmp_path.rglob(".tmp-*"))
    jobs = {j.path(tmp_path): j for j in experiment.job_grid(
        (0.4, 1.2), 30, objective="toy", settings=GASettings(pop_size=200, generations=40))}
    for p in files:
        assert store.inspect(jobs[p], p).status == "cached"
    assert "interrupted by" in (tmp_path / "sweep.log").read_text()


def test_compute_job_is_executor_independent():
    job = experiment.Job(chi=1.2, objective="toy", settings=GASettings(pop_size=8, generations=2))
    a = executors.compute_job(job).document
    with executors.ProcessPoolJobExecutor(1) as ex:
        b = next(ex.map_unordered([job])).result.document
    assert a == b
