"""The MO-GA sweep over the predictor order chi: run the jobs that have no usable file yet.

The pieces live one layer each, importing only downwards:

- :mod:`fosp_utils.experiment`: jobs, seeds, the chi grid, the objectives;
- :mod:`fosp_utils.store`: the result file format (documented there),
  strict encoding, atomic writes, the rule for a usable file, the locks;
- :mod:`fosp_utils.executors`: in-process, local process-pool and shared-pool executors;
- this module: :func:`run_sweep`, which ties them together, and the names
  the command line and :mod:`fosp_utils.results` use;
- :mod:`fosp_utils.cluster`: the dask.distributed executor.

A file's content depends only on its job, so results are byte-identical
whatever the number of workers, whichever other jobs run alongside, and
whichever executor ran them.

Resume rule (:func:`fosp_utils.store.inspect`). An existing file is reused
only if it is a regular file that parses as strict JSON, carries this
schema and version and structure, its ``payload_sha256`` matches, and its
configuration, code version and package versions equal the job's.
Otherwise a warning is issued, the file is moved aside (``<name>.stale``
when it is merely older code or packages, ``<name>.rejected`` when it is
corrupt or foreign) and the job is recomputed: nothing is overwritten.

Concurrent sweeps into one folder cooperate through the store's locks: a
job another live sweep is computing is waited for, not computed twice.
"""

from __future__ import annotations

import math
import os
import signal
import sys
import time
import warnings
from collections.abc import Iterable, Iterator
from contextlib import ExitStack
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

from fosp_utils.executors import (
    ComputedJob,
    InProcessExecutor,
    JobExecutor,
    JobRun,
    ProcessPoolJobExecutor,
    SharedPoolExecutor,
    compute_job,
    single_thread_env,
)
from fosp_utils.experiment import (
    METHODS,
    OBJECTIVES,
    PAPER_CHIS,
    Job,
    canonical,
    job_grid,
    job_seed,
    make_jobs,
)
from fosp_utils.store import (
    SCHEMA,
    SCHEMA_VERSION,
    FolderStore,
    ResultError,
    code_version,
    encode,
    inspect,
    package_versions,
    read_result,
    result_document,
    set_aside,
    write_result,
)

__all__ = [
    "SCHEMA",
    "SCHEMA_VERSION",
    "PAPER_CHIS",
    "METHODS",
    "OBJECTIVES",
    "Job",
    "JobOutcome",
    "SweepReport",
    "SweepInterrupted",
    "ResultError",
    "ComputedJob",
    "JobRun",
    "JobExecutor",
    "InProcessExecutor",
    "ProcessPoolJobExecutor",
    "SharedPoolExecutor",
    "SHARED_POOL_OVERHEAD",
    "local_executor",
    "make_jobs",
    "job_grid",
    "job_seed",
    "code_version",
    "package_versions",
    "single_thread_env",
    "compute_job",
    "run_job",
    "run_sweep",
    "result_document",
    "write_result",
    "read_result",
]


#: What a job costs the sweep's own process on the shared pool (its GA steps,
#: the hand-offs of its populations, its result document), relative to its
#: simulations: about 0.07 on the paper's jobs (measured 2026-12-18).
SHARED_POOL_OVERHEAD = 0.07


def local_executor(n_jobs: int | None, workers: int, context: str = "spawn") -> JobExecutor:
    """The local executor :func:`run_sweep` uses for ``n_jobs`` jobs on ``workers`` processes.

    Whole jobs on a :class:`ProcessPoolJobExecutor` take ``ceil(J / W)``
    rounds of ``W`` jobs, so the last round may leave workers idle; a
    :class:`SharedPoolExecutor` keeps every worker busy to the end but costs
    this process :data:`SHARED_POOL_OVERHEAD` of each job. The shared pool is
    chosen when it saves time, ``ceil(J / W) W > (1 + overhead) J``: a sweep
    of one job (then both cores work on it), the paper's 9 jobs on 2 workers
    (10 > 9.63); not the 21-seed study's 189 (190 < 202), nor an unknown count.
    """
    if n_jobs is not None and n_jobs > 0 and (
            math.ceil(n_jobs / workers) * workers > (1 + SHARED_POOL_OVERHEAD) * n_jobs):
        return SharedPoolExecutor(workers, context)
    return ProcessPoolJobExecutor(workers, context)


def run_job(job: Job, out: str | os.PathLike[str]) -> tuple[int, float]:
    """Run one job in this process and write its file. Returns ``(evaluations, wall seconds)``."""
    done = compute_job(job)
    write_result(job.path(out), done.document)
    return done.n_evaluations, done.seconds


@dataclass(frozen=True)
class JobOutcome:
    """What happened to one job.

    ``status`` is ``"cached"`` (valid file reused, possibly just written by
    another sweep), ``"computed"`` (no file), ``"stale"`` (older code or
    packages; kept aside and recomputed), ``"rejected"`` (corrupt or
    foreign; moved aside and recomputed) or ``"failed"`` (every attempt
    failed, or the worker ran other code; no file written, and ``message``
    says why). ``attempts`` counts the submissions (0 when cached).
    """

    job: Job
    path: Path
    status: str
    n_evaluations: int = 0
    seconds: float = 0.0
    message: str = ""
    attempts: int = 0


@dataclass(frozen=True)
class SweepReport:
    """Outcomes of all jobs and the sweep's wall time in seconds."""

    outcomes: tuple[JobOutcome, ...]
    seconds: float

    def count(self, status: str) -> int:
        """Number of jobs with this status."""
        return sum(o.status == status for o in self.outcomes)

    @property
    def n_evaluations(self) -> int:
        """Evaluations actually run in this sweep."""
        return sum(o.n_evaluations for o in self.outcomes)

    @property
    def failures(self) -> tuple[JobOutcome, ...]:
        """The jobs that failed (no result file)."""
        return tuple(o for o in self.outcomes if o.status == "failed")

    def failure_summary(self) -> str:
        """One paragraph per failed job: its file, full configuration and last error."""
        parts = []
        for o in self.failures:
            parts.append(f"FAILED {o.job.tag}/{o.job.filename} after {o.attempts} attempt(s)\n"
                         f"  config: {canonical(encode(o.job.config()))}\n"
                         f"  error: {o.message}")
        return "\n".join(parts)


class SweepInterrupted(KeyboardInterrupt):
    """The sweep was stopped by a signal; every job finished before it has its file.

    Attributes
    ----------
    signum : int
        ``signal.SIGINT`` or ``signal.SIGTERM``.
    report : SweepReport
        The jobs dealt with before the interrupt.
    """

    def __init__(self, signum: int, report: SweepReport) -> None:
        super().__init__(signum)
        self.signum, self.report = signum, report


def _last_line(message: str) -> str:
    lines = [ln for ln in message.splitlines() if ln.strip()]
    return lines[-1].strip() if lines else ""


def _log(out: Path, line: str) -> None:
    out.mkdir(parents=True, exist_ok=True)
    stamp = time.strftime("%Y-%m-%dT%H:%M:%S")
    # One write per line in append mode: concurrent sweeps interleave lines, not bytes.
    with open(out / "sweep.log", "a", encoding="utf-8") as fh:
        fh.write(f"{stamp} {line}\n")


def run_sweep(
    jobs: Iterable[Job],
    out: str | os.PathLike[str] = "results",
    *,
    workers: int = 1,
    progress: bool = True,
    context: str = "spawn",
    in_process: bool | None = None,
    executor: JobExecutor | None = None,
    retries: int = 2,
) -> SweepReport:
    """Run the jobs that have no valid result file yet; reuse the others.

    Parameters
    ----------
    jobs : iterable of Job
        Consumed lazily (e.g. a :class:`fosp_utils.experiment.JobGrid`):
        each job is checked and claimed just before it is submitted.
    out : path
        Root of the result tree (default ``results/``).
    workers : int
        Worker processes of the default executor, >= 1.
    progress : bool
        Show a tqdm bar (on stderr) of jobs and evaluations.
    context : {"spawn", "forkserver"}
        Start method of the default process pool.
    in_process : bool or None
        Run the jobs in this process instead of a pool; default: only when
        ``workers == 1``. Pool workers are started with one BLAS/OpenMP
        thread each (unless those variables are set), which this process,
        having imported numpy already, cannot get; the CLI therefore always
        uses the pool.
    executor : JobExecutor or None
        Where the jobs run, e.g. :class:`fosp_utils.cluster.DaskExecutor`;
        it is left open for the caller to close. Default:
        :func:`local_executor` of ``workers`` processes (or an
        :class:`InProcessExecutor`, see ``in_process``), closed at the end.
    retries : int
        Resubmissions of a job whose attempt failed (>= 0; default 2).

    Returns
    -------
    SweepReport
        A job that failed every attempt has status ``"failed"`` and no
        file; the other jobs are completed regardless. Check
        :attr:`SweepReport.failures`: this function does not raise for them.

    Raises
    ------
    SweepInterrupted
        On KeyboardInterrupt (or a signal turned into one): running jobs
        are dropped, finished ones keep their files.
    """
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    if context not in ("spawn", "forkserver"):
        raise ValueError(f"context must be 'spawn' or 'forkserver', got {context!r}")
    if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
        raise ValueError(f"retries must be an integer >= 0, got {retries!r}")
    if executor is not None and not isinstance(executor, JobExecutor):
        raise ValueError(f"executor must be a JobExecutor, got {type(executor).__name__}")
    out = Path(out)
    run = _Run(out, n_jobs=len(jobs) if hasattr(jobs, "__len__") else None)  # type: ignore[arg-type]
    with ExitStack() as stack:
        # Registered first, so closed last: the locks outlive the executor.
        stack.callback(run.close_stores)
        if progress:
            from tqdm import tqdm

            # disable=None: no bar when stderr is not a terminal (CI logs, make -s).
            run.bar = tqdm(total=run.n_jobs, unit="job", file=sys.stderr, desc="sweep",
                           dynamic_ncols=True, disable=None)
            stack.callback(run.bar.close)
        if executor is None:
            if in_process is None:
                in_process = workers == 1
            executor = stack.enter_context(
                InProcessExecutor() if in_process else local_executor(run.n_jobs, workers, context))
        run.executor = executor
        try:
            for r in executor.map_unordered(run.candidates(jobs, first=True), retries=retries):
                run.finish(r)
            while run.deferred:
                # Jobs another sweep held: wait for each, then reuse or compute it.
                again, run.deferred = run.deferred, []
                for r in executor.map_unordered(run.candidates(again, first=False),
                                                retries=retries):
                    run.finish(r)
        except KeyboardInterrupt as e:
            signum = getattr(e, "signum", signal.SIGINT)
            rep = run.report()
            written = sum(o.status in ("computed", "stale", "rejected") for o in rep.outcomes)
            _log(out, f"sweep interrupted by {signal.Signals(signum).name}: {written} jobs "
                      f"written, {len(run.held)} running jobs dropped")
            raise SweepInterrupted(signum, rep) from None
    rep = run.report()
    _log(out, f"sweep: {len(rep.outcomes)} jobs ({rep.count('cached')} cached, "
              f"{rep.count('failed')} failed), {rep.n_evaluations} evaluations, "
              f"{rep.seconds:.2f} s wall, executor: {executor.name}")
    return rep


class _Run:
    """The state of one :func:`run_sweep` call: claims held, outcomes so far."""

    @cached_property
    def code(self) -> dict[str, str]:
        # On first need: hashing the result-code modules takes about 0.16 s,
        # which a fresh sweep on the shared pool spends while its workers run.
        return code_version()

    def __init__(self, out: Path, n_jobs: int | None) -> None:
        self.out, self.n_jobs = out, n_jobs
        self.t0 = time.perf_counter()
        self.packages = package_versions()
        self.order: list[Path] = []
        self.seen: set[Path] = set()
        self.outcomes: dict[Path, JobOutcome] = {}
        self.held: dict[Path, tuple[Job, str, str]] = {}
        self.deferred: list[Job] = []
        self.stores: dict[Path, FolderStore] = {}
        self.done_evals = 0
        self.checked = False
        self.bar: object | None = None
        self.executor: JobExecutor | None = None

    def close_stores(self) -> None:
        for st in self.stores.values():
            st.close()

    def store_for(self, directory: Path) -> FolderStore:
        if directory not in self.stores:
            st = FolderStore(directory)
            for old, moved in st.set_aside:
                why = f"{old} was not a folder of results; moved to {moved.name}"
                warnings.warn(f"recomputing: {why}", RuntimeWarning, stacklevel=5)
                _log(self.out, f"rejected {old.name}: {why}")
            self.stores[directory] = st
        return self.stores[directory]

    def settle(self, path: Path, outcome: JobOutcome) -> None:
        self.outcomes[path] = outcome
        if self.bar is not None:
            self.bar.update(1)  # type: ignore[attr-defined]

    def report(self) -> SweepReport:
        return SweepReport(tuple(self.outcomes[k] for k in self.order if k in self.outcomes),
                           time.perf_counter() - self.t0)

    def candidates(self, source: Iterable[Job], *, first: bool) -> Iterator[Job]:
        """The jobs to compute, each claimed; reused ones settled, claimed-elsewhere deferred.

        On the first pass a claim held by another sweep defers the job; on
        later passes (``first=False``) the claim is waited for.
        """
        for job in source:
            path = job.path(self.out)
            if first:
                if path in self.seen:
                    raise ValueError("jobs: two jobs write the same file "
                                     f"(repeated chi and seed index: {path.name})")
                self.seen.add(path)
                self.order.append(path)
            st = self.store_for(path.parent)
            if not st.claim(job.filename, block=not first):
                self.deferred.append(job)  # another live sweep is on it; come back later
                continue
            # A missing file needs no code hash (inspect's first rule).
            verdict = inspect(job, path, self.code if os.path.lexists(path) else None,
                              self.packages)
            if verdict.status == "cached":
                st.release(job.filename)
                self.settle(path, JobOutcome(job, path, "cached", message="" if first else
                                             "computed by another sweep"))
                continue
            status, why = ("computed", "") if verdict.status == "missing" else (
                verdict.status, verdict.reason)
            if verdict.status in ("stale", "rejected"):
                moved = set_aside(path, verdict.status)
                why = f"{why}; moved to {moved.name}"
                warnings.warn(f"recomputing: {why}", RuntimeWarning, stacklevel=5)
                _log(self.out, f"{status} {job.tag}/{job.filename}: {why}")
            self.held[path] = (job, status, why)
            if not self.checked:
                # Local executors run this very code and check nothing.
                if type(self.executor).check is not JobExecutor.check:
                    self.executor.check(self.code, self.packages)  # type: ignore[union-attr]
                self.checked = True
            yield job

    def finish(self, r: JobRun) -> None:
        """Write (or record the failure of) a job that came back; release its claim."""
        path = r.job.path(self.out)
        job, status, why = self.held[path]
        try:
            self._settle_run(r, path, job, status, why)
        finally:
            del self.held[path]
            self.stores[path.parent].release(job.filename)
        if self.bar is not None:
            self.bar.set_postfix_str(f"evals {self.done_evals}")  # type: ignore[attr-defined]

    def _settle_run(self, r: JobRun, path: Path, job: Job, status: str, why: str) -> None:
        name = f"{job.tag}/{job.filename}"
        for k, err in enumerate(r.errors, 1):
            _log(self.out, f"attempt {k} of {name} failed:\n{err}")
        result = r.result
        if result is not None and result.document.get("code") != self.code:
            # The source files may have been edited since the sweep started:
            # the document then carries the current hash, which the next
            # resume will compare against.
            self.code = code_version()
        if result is not None and (result.document.get("code") != self.code
                                   or result.document.get("packages") != self.packages):
            # Written, the file would be "stale" at the next resume: refuse it now.
            doc = result.document
            msg = (f"the worker ran other code or packages (code {doc.get('code')}, "
                   f"packages {doc.get('packages')}; here: code {self.code}, "
                   f"packages {self.packages})")
            self.settle(path, JobOutcome(job, path, "failed", message=msg, attempts=r.attempts))
            _log(self.out, f"failed {name}: {msg}")
        elif result is None:
            msg = _last_line(r.errors[-1])
            self.settle(path, JobOutcome(job, path, "failed", message=msg, attempts=r.attempts))
            _log(self.out, f"failed {name} after {r.attempts} attempt(s): {msg}")
        else:
            write_result(path, result.document)
            n, sec = result.n_evaluations, result.seconds
            self.done_evals += n
            self.settle(path, JobOutcome(job, path, status, n, sec, why, r.attempts))
            _log(self.out, f"{status} {name}: {n} evaluations in {sec:.2f} s "
                           f"({n / sec if sec > 0 else math.inf:.1f}/s)"
                           + (f" at attempt {r.attempts}" if r.attempts > 1 else ""))
