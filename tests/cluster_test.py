"""Tests of the sweep's executors: dask LocalCluster vs process pool, worker death, failures.

Destructive tests (killed workers, patched objectives) get a cluster of
their own; the others share one. Worker-side faults are injected with a
WorkerPlugin that wraps the ``toy`` objective on the workers only, so the
files the workers produce can be compared with an untouched local run.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from concurrent.futures import Future

import distributed
import pytest

from fosp_utils import cluster as cluster_mod
from fosp_utils import sweep
from fosp_utils.__main__ import main
from fosp_utils.moga import GASettings

SHORT = GASettings(pop_size=8, generations=2)
TIMEOUT = 120  # seconds; generous, only to turn a hang into a failure


def tree(root):
    """{relative path: bytes} of every result file under root."""
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*.json"))}


def toy_jobs(**kw):
    return sweep.make_jobs((0.4, 1.2), 2, settings=SHORT, objective="toy", **kw)


def _client():
    """A client of a fresh 2-worker LocalCluster, closed with its cluster afterwards."""
    cluster = cluster_mod.start_local_cluster(2)
    client = distributed.Client(cluster, timeout=TIMEOUT)
    try:
        client.wait_for_workers(2, timeout=TIMEOUT)
        yield client
    finally:
        client.close()
        cluster.close()


@pytest.fixture(scope="module")
def shared_client():
    yield from _client()


@pytest.fixture
def own_client():
    """A cluster of its own, for tests that kill or patch workers."""
    yield from _client()


class PatchToy(distributed.WorkerPlugin):
    """Wrap the ``toy`` objective on each worker for one victim ``(chi, seed_index)``.

    ``mode="die-once"``: the victim's first evaluation kills its worker
    process, after creating ``marker`` so that the retry runs normally.
    ``mode="raise"``: the victim always raises.
    """

    def __init__(self, victim, mode, marker=None):
        self.victim, self.mode, self.marker = victim, mode, marker

    def setup(self, worker):
        from fosp_utils import toy_problems as s

        original = s.toy
        victim, mode, marker = self.victim, self.mode, self.marker

        def factory(job):
            f = original(job)
            if (job.chi, job.seed_index) != victim:
                return f

            def g(X):
                if mode == "raise":
                    raise ArithmeticError("injected failure")
                if not os.path.exists(marker):
                    open(marker, "w").close()
                    os._exit(1)
                return f(X)

            return g

        s.toy = factory


@pytest.mark.slow
def test_local_cluster_files_equal_pool_files(shared_client, tmp_path):
    jobs = toy_jobs()
    # The real objective too, kept tiny: 8 evaluations per job.
    jobs += sweep.make_jobs((0.6, 1.4), 1, settings=GASettings(pop_size=4, generations=1))
    pool = sweep.run_sweep(jobs, tmp_path / "pool", workers=2, progress=False)
    ex = cluster_mod.DaskExecutor(shared_client)
    report = sweep.run_sweep(jobs, tmp_path / "dask", executor=ex, progress=False)
    assert pool.count("computed") == report.count("computed") == 6
    assert all(o.attempts == 1 for o in report.outcomes)
    a, b = tree(tmp_path / "pool"), tree(tmp_path / "dask")
    assert len(a) == 6 and a == b
    assert shared_client.status == "running"  # a borrowed client stays open


@pytest.mark.slow
def test_resume_across_executors(shared_client, tmp_path):
    jobs, out = toy_jobs(), tmp_path / "resumed"
    sweep.run_sweep(jobs[:3], out, workers=2, progress=False)  # the pool did three
    before = {j.path(out): j.path(out).stat().st_mtime_ns for j in jobs[:3]}
    ex = cluster_mod.DaskExecutor(shared_client)
    report = sweep.run_sweep(jobs, out, executor=ex, progress=False)
    assert [o.status for o in report.outcomes] == ["cached"] * 3 + ["computed"]
    assert report.n_evaluations == SHORT.n_evaluations
    assert all(p.stat().st_mtime_ns == t for p, t in before.items())
    sweep.run_sweep(jobs, tmp_path / "fresh", workers=1, progress=False)
    assert tree(tmp_path / "fresh") == tree(out)


def test_workers_compute_with_one_blas_thread(shared_client):
    env = shared_client.run(
        lambda: {k: os.environ.get(k) for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS",
                                                 "MKL_NUM_THREADS")})
    assert len(env) == 2
    assert all(e == sweep.single_thread_env() for e in env.values())
    info = shared_client.scheduler_info()["workers"]
    assert [w["nthreads"] for w in info.values()] == [1, 1]


def test_check_refuses_workers_with_other_code(shared_client):
    ex = cluster_mod.DaskExecutor(shared_client)
    ex.check(sweep.code_version(), sweep.package_versions())  # same tree: accepted
    other = dict(sweep.code_version(), source_sha256="0" * 64)
    with pytest.raises(cluster_mod.ClusterError, match="2 worker.*other code"):
        ex.check(other, sweep.package_versions())


@pytest.mark.slow
def test_killed_worker_mid_sweep_still_gives_identical_files(own_client, tmp_path):
    jobs = toy_jobs()
    marker = tmp_path / "killed-once"
    own_client.register_plugin(PatchToy((1.2, 0), "die-once", str(marker)), name="patch")
    ex = cluster_mod.DaskExecutor(own_client)
    report = sweep.run_sweep(jobs, tmp_path / "dask", executor=ex, progress=False)
    assert marker.exists()  # the worker did die
    assert report.count("computed") == 4 and not report.failures
    victim = next(o for o in report.outcomes if (o.job.chi, o.job.seed_index) == (1.2, 0))
    assert victim.attempts == 2
    assert "KilledWorker" in (tmp_path / "dask" / "sweep.log").read_text()
    sweep.run_sweep(jobs, tmp_path / "pool", workers=2, progress=False)
    assert tree(tmp_path / "dask") == tree(tmp_path / "pool")


@pytest.mark.slow
def test_always_failing_job_is_reported_and_others_written(own_client, tmp_path, capsys):
    own_client.register_plugin(PatchToy((0.4, 1), "raise"), name="patch")
    out = tmp_path / "out"
    args = ["sweep", "--objective", "toy", "--chi", "0.4", "1.2", "--seeds", "2",
            "--pop", "8", "--gens", "2", "--out", str(out), "--no-progress",
            "--scheduler", own_client.scheduler.address, "--retries", "1"]
    assert main(args) == 1
    err = capsys.readouterr().err
    assert "1 failed" in err and "after 2 attempt(s)" in err
    assert "ArithmeticError: injected failure" in err
    assert '"chi":0.4' in err and '"seed_index":1' in err and '"pop_size":8' in err
    written = tree(out)
    assert len(written) == 3 and not any("chi0.4_seed001" in k for k in written)
    log = (out / "sweep.log").read_text()
    assert log.count("ArithmeticError: injected failure") == 3  # two attempts, the verdict
    with pytest.raises(SystemExit) as exc:  # a cluster's workers are its own
        main(args + ["--workers", "2"])
    assert exc.value.code == 2


@pytest.mark.slow
def test_cli_local_cluster_matches_pool(tmp_path, capsys):
    args = ["sweep", "--objective", "zdt1", "--chi", "0.4", "1.2", "--seeds", "2",
            "--pop", "8", "--gens", "2", "--no-progress", "--workers", "2"]
    assert main(args + ["--out", str(tmp_path / "pool")]) == 0
    assert main(args + ["--out", str(tmp_path / "dask"), "--scheduler", "local-cluster"]) == 0
    assert "4 computed" in capsys.readouterr().err
    a = tree(tmp_path / "pool")
    assert len(a) == 4 and a == tree(tmp_path / "dask")


def test_unreachable_scheduler_is_a_clear_error():
    with pytest.raises(cluster_mod.ClusterError, match="cannot reach"):
        cluster_mod.connect("tcp://127.0.0.1:9", timeout=2)


class _OtherCode(sweep.JobExecutor):
    """Computes in-process, then pretends the worker had other code."""

    name = "other-code"

    def submit(self, job):
        fut = Future()
        done = sweep.compute_job(job)
        done.document["code"] = {"fosp_utils": "0.0", "source_sha256": "0" * 64}
        fut.set_result(done)
        return fut


def test_documents_from_other_code_are_refused_not_written(tmp_path):
    jobs = toy_jobs()[:1]
    report = sweep.run_sweep(jobs, tmp_path, executor=_OtherCode(), progress=False)
    assert report.count("failed") == 1 and "other code" in report.failures[0].message
    assert not tree(tmp_path)


def _spawned_children():
    """Pids of this process's multiprocessing-spawned children, from /proc."""
    me, kids = os.getpid(), set()
    for d in filter(str.isdigit, os.listdir("/proc")):
        try:
            stat = open(f"/proc/{d}/stat").read().rsplit(")", 1)[1].split()
            cmd = open(f"/proc/{d}/cmdline", "rb").read()
        except OSError:
            continue
        if int(stat[1]) == me and stat[0] != "Z" and b"spawn_main" in cmd:
            kids.add(int(d))
    return kids


@pytest.mark.slow
@pytest.mark.skipif(not os.path.exists("/proc/self/stat"), reason="needs /proc")
def test_pool_restarts_after_a_worker_dies(tmp_path):
    job = toy_jobs()[0]
    expected = sweep.compute_job(job).document
    before = _spawned_children()
    with sweep.ProcessPoolJobExecutor(1) as ex:
        first = next(ex.map_unordered([job]))
        assert first.result.document == expected
        workers = _spawned_children() - before
        assert len(workers) == 1
        for pid in workers:
            os.kill(pid, signal.SIGKILL)
        runs = list(ex.map_unordered([job], retries=2))
        assert _spawned_children() - before - workers  # a fresh worker did the job
    assert len(runs) == 1 and runs[0].result.document == expected


def test_retries_are_bounded_and_validated(tmp_path):
    class Failing(sweep.JobExecutor):
        calls = 0

        def submit(self, job):
            Failing.calls += 1
            raise OSError("no workers")

    report = sweep.run_sweep(toy_jobs()[:2], tmp_path, executor=Failing(), retries=3,
                             progress=False)
    assert Failing.calls == 8 and report.count("failed") == 2
    assert report.failures[0].attempts == 4 and "OSError: no workers" in report.failures[0].message
    with pytest.raises(ValueError, match="retries"):
        sweep.run_sweep(toy_jobs(), tmp_path, retries=-1)


BLOCK_DASK = """
import sys

class Block:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in ("dask", "distributed"):
            raise ModuleNotFoundError(f"No module named {name!r} (blocked)")

sys.meta_path.insert(0, Block())
import fosp_utils, fosp_utils.sweep
from fosp_utils.__main__ import main
assert main(sys.argv[1:]) == 0
loaded = sorted(m for m in sys.modules if m.split(".")[0] in ("dask", "distributed"))
assert not loaded, loaded
"""


def test_package_and_default_sweep_work_without_dask(tmp_path):
    args = ["sweep", "--objective", "toy", "--chi", "0.5", "--pop", "8", "--gens", "2",
            "--workers", "1", "--no-progress", "--out", str(tmp_path)]
    proc = subprocess.run([sys.executable, "-c", BLOCK_DASK, *args], capture_output=True,
                          text=True, timeout=TIMEOUT)
    assert proc.returncode == 0, proc.stderr
    assert len(tree(tmp_path)) == 1
    # Asking for a cluster without dask says what is missing.
    proc = subprocess.run(
        [sys.executable, "-c", BLOCK_DASK.replace("== 0", "== 2"), *args, "--scheduler",
         "local-cluster"], capture_output=True, text=True, timeout=TIMEOUT)
    assert proc.returncode == 0, proc.stderr
    assert "dask" in proc.stderr and "distributed" in proc.stderr


@pytest.mark.slow
def test_cli_local_cluster_matches_pool_for_nsga2(tmp_path, capsys):
    # The nsga2 engine (DEAP operators) draws from a private Random, so dask's
    # own use of the global `random` cannot change its files.
    args = ["sweep", "--engine", "nsga2", "--objective", "toy", "--chi", "0.6", "1.0", "1.4",
            "1.8", "--pop", "8", "--gens", "4", "--no-progress", "--workers", "2"]
    assert main(args + ["--out", str(tmp_path / "pool")]) == 0
    assert main(args + ["--out", str(tmp_path / "dask"), "--scheduler", "local-cluster"]) == 0
    a = tree(tmp_path / "pool")
    assert len(a) == 4 and a == tree(tmp_path / "dask")
