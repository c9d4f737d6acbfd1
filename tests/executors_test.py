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


# Toy jobs run whole in the workers; simulated ones ("evaluate") run their GA
# in threads of the CLI and send their populations to the workers
# (executors.SharedPoolExecutor). Both must stop cleanly.
# (CLI arguments, job_grid arguments). 5 simulated jobs on 2 workers: the
# shared pool (sweep.local_executor), whose jobs all finish near the end.
_SWEEPS = {
    "toy": (["--objective", "toy", "--chi", "0.4", "1.2", "--seeds", "30", "--pop", "200",
             "--gens", "40"],
            dict(chis=(0.4, 1.2), seeds=30, objective="toy",
                 settings=GASettings(pop_size=200, generations=40))),
    "evaluate": (["--chi", "0.4", "--seeds", "5", "--pop", "30", "--gens", "30"],
                 dict(chis=(0.4,), seeds=5, settings=GASettings(pop_size=30, generations=30))),
}


def _start_cli(out, *extra, kind="toy"):
    # Long enough jobs that workers are busy when the signal arrives.
    args = [sys.executable, "-m", "fosp_utils", "sweep", *_SWEEPS[kind][0], "--workers", "2",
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
@pytest.mark.parametrize("kind", ["toy", "evaluate"])
def test_workers_exit_when_the_cli_is_killed(tmp_path, kind):
    proc = _start_cli(tmp_path, kind=kind)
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
@pytest.mark.parametrize("kind", ["toy", "evaluate"])
@pytest.mark.parametrize(("sig", "status"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_signal_ends_the_sweep_with_finished_jobs_saved(tmp_path, sig, status, kind):
    proc = _start_cli(tmp_path, kind=kind)
    kids = _workers(proc.pid)
    if kind == "toy":
        _wait_for(lambda: list(tmp_path.rglob("chi*_seed*.json")))  # some jobs finished
    else:
        time.sleep(1.0)  # the jobs progress together: signal while they run
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=TIMEOUT)
    assert proc.returncode == status, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "interrupted by " + sig.name in lines[0], err
    assert "Traceback" not in err
    _wait_for(lambda: not any(_alive(k) for k in kids), timeout=20)
    files = list(tmp_path.rglob("chi*_seed*.json"))
    assert (files or kind != "toy") and not list(tmp_path.rglob(".tmp-*"))
    jobs = {j.path(tmp_path): j for j in experiment.job_grid(**_SWEEPS[kind][1])}
    for p in files:
        assert store.inspect(jobs[p], p).status == "cached"
    assert "interrupted by" in (tmp_path / "sweep.log").read_text()


def test_compute_job_is_executor_independent():
    job = experiment.Job(chi=1.2, objective="toy", settings=GASettings(pop_size=8, generations=2))
    a = executors.compute_job(job).document
    with executors.ProcessPoolJobExecutor(1) as ex:
        b = next(ex.map_unordered([job])).result.document
    assert a == b


def _files(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*.json"))}


def test_simulated_jobs_give_the_same_bytes_on_every_local_executor(tmp_path):
    # The shared pool scores each job's populations in parts, in other
    # processes, interleaved with other jobs; gamultiobj's GA runs in threads
    # here and nsga2's whole in a worker. None of it may change a byte.
    from fosp_utils import sweep

    small = GASettings(pop_size=10, generations=3)
    jobs = [*experiment.job_grid((0.6, 1.4), 2, settings=small),
            *experiment.job_grid((1.0,), 1, settings=GASettings(engine="nsga2", pop_size=8,
                                                               generations=2))]
    sweep.run_sweep(jobs, tmp_path / "here", workers=1, progress=False)
    with executors.SharedPoolExecutor(2, in_flight=3) as ex:
        sweep.run_sweep(jobs, tmp_path / "shared", executor=ex, progress=False)
    with executors.ProcessPoolJobExecutor(2) as ex:
        sweep.run_sweep(jobs, tmp_path / "pool", executor=ex, progress=False)
    here = _files(tmp_path / "here")
    assert len(here) == 5
    assert _files(tmp_path / "shared") == here == _files(tmp_path / "pool")


def test_one_simulated_job_splits_its_populations_over_the_workers():
    ex = executors.SharedPoolExecutor(3)
    assert ex.parts(30) == 2 and ex.parts(40) == 3 and ex.parts(5) == 1  # parts of <= CHUNK
    ex._active = 3  # as many jobs as workers: one part each
    assert ex.parts(30) == 1
    with pytest.raises(ValueError, match="in_flight"):
        executors.SharedPoolExecutor(2, in_flight=0)
