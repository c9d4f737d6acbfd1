"""Where sweep jobs run: one small executor interface, in-process and a local process pool.

Jobs run through :class:`JobExecutor` (``submit(job) -> Future`` and, built
on it, ``map_unordered(jobs)`` with bounded retries). This module has
:class:`InProcessExecutor` and :class:`ProcessPoolJobExecutor` (``spawn``
context, one BLAS thread per worker), the default;
:mod:`fosp_utils.cluster` adds a dask.distributed one. Executors only
compute: a job comes back as its result document (:func:`compute_job`) and
the client writes the file, so no worker ever writes into the result tree.

Pool workers ignore SIGINT (the client decides what an interrupt does) and
exit by themselves when their parent process dies, so a killed sweep leaves
no orphan workers.
"""

from __future__ import annotations

import multiprocessing
import os
import random
import signal
import threading
import time
import traceback
from abc import ABC, abstractmethod
from collections.abc import Iterable, Iterator
from concurrent.futures import (
    FIRST_COMPLETED,
    Executor,
    Future,
    InvalidStateError,
    ProcessPoolExecutor,
    ThreadPoolExecutor,
    wait,
)
from concurrent.futures.process import BrokenProcessPool
from contextlib import ExitStack, contextmanager, nullcontext
from dataclasses import dataclass

from fosp_utils.experiment import Job, objective_entry, objective_function
from fosp_utils.store import (
    code_version,
    known_fingerprints,
    result_document,
    seed_fingerprints,
)

__all__ = [
    "ComputedJob",
    "JobRun",
    "JobExecutor",
    "InProcessExecutor",
    "ProcessPoolJobExecutor",
    "SharedPoolExecutor",
    "THREAD_SAFE_ENGINES",
    "compute_job",
    "job_simulates",
    "single_thread_env",
    "PARENT_POLL_SECONDS",
]

#: How often a pool worker checks that its parent is alive.
PARENT_POLL_SECONDS = 0.25
#: How long an abort waits for a killed pool's thread to wind up.
ABORT_JOIN_SECONDS = 5.0


@dataclass(frozen=True)
class ComputedJob:
    """A finished job as it travels from a worker to the client.

    ``document`` is :func:`fosp_utils.store.result_document`'s output (plain
    JSON types, so it pickles exactly); ``seconds`` is the job's wall time
    on the worker.
    """

    document: dict[str, object]
    n_evaluations: int
    seconds: float


# The nsga2 engine binds DEAP's operator modules to the run's private Random
# for the run's duration (fosp_utils.moga); that binding is per process, so
# one job at a time per process, even when an executor runs several threads in
# one process (a dask worker with --nthreads > 1).
_RANDOM_LOCK = threading.Lock()
#: Engines whose runs touch no process-wide state: gamultiobj draws from its
#: own numpy Generator and never from the random module.
THREAD_SAFE_ENGINES = frozenset({"gamultiobj"})


@contextmanager
def _own_random() -> Iterator[None]:
    """This process's random module for one run: locked, its state restored after."""
    with _RANDOM_LOCK:
        state = random.getstate()
        try:
            yield
        finally:
            random.setstate(state)


def compute_job(job: Job) -> ComputedJob:
    """Run one job and return its result document; nothing is written.

    This is the function executors send to their workers. The global
    :mod:`random` state is saved and restored, so running a job in-process
    leaves the caller's random stream untouched.
    """
    from fosp_utils.moga import run

    t0 = time.perf_counter()
    # gamultiobj draws from its own numpy Generator and never touches the
    # random module, so several of its runs may share a process
    # (SharedPoolExecutor runs them in threads).
    guard = nullcontext() if job.settings.engine in THREAD_SAFE_ENGINES else _own_random()
    with guard:
        res = run(objective_function(job), job.space, job.settings, job.seed)
    doc = result_document(job, res)
    return ComputedJob(doc, len(res.F_eval), time.perf_counter() - t0)


def job_simulates(job: Job) -> bool:
    """Whether ``job``'s objective simulates its designs (:mod:`fosp_utils.objectives`)."""
    return objective_entry(job.objective).factory.startswith("fosp_utils.objectives:")


@dataclass(frozen=True)
class JobRun:
    """A job's last word from :meth:`JobExecutor.map_unordered`.

    ``result`` is ``None`` when every attempt failed; ``errors`` lists one
    message per failed attempt (full tracebacks), oldest first.
    """

    job: Job
    result: ComputedJob | None
    errors: tuple[str, ...] = ()

    @property
    def attempts(self) -> int:
        """Submissions made for this job."""
        return len(self.errors) + (self.result is not None)


def _describe(e: BaseException) -> str:
    return "".join(traceback.format_exception(type(e), e, e.__traceback__)).rstrip()


class JobExecutor(ABC):
    """Where jobs run: ``submit(job)`` returns a :class:`concurrent.futures.Future`.

    A subclass implements :meth:`submit` (and :meth:`close` if it holds
    resources); the future's result is :func:`compute_job`'s
    :class:`ComputedJob`. :meth:`map_unordered`, shared by all executors,
    keeps at most :attr:`capacity` jobs in flight and resubmits failed ones.
    Executors are context managers that call :meth:`close` on exit, and
    :meth:`abort` instead when the block ends with an interrupt.
    """

    #: Shown in the log.
    name: str = "executor"
    #: Jobs in flight at once; ``None``: all.
    capacity: int | None = None

    @abstractmethod
    def submit(self, job: Job) -> Future[ComputedJob]:
        """Start ``job`` (:func:`compute_job`) somewhere; return its future."""

    def check(self, code: dict[str, str], packages: dict[str, str]) -> None:  # noqa: B027
        """Refuse, before any job runs, workers that would write other results.

        The default does nothing: local executors run this very code.

        Raises
        ------
        RuntimeError
            If a worker has another code or package version than ``code`` and ``packages``.
        """

    def close(self) -> None:  # noqa: B027 -- executors without resources need nothing
        """Release the workers; outstanding jobs are cancelled."""

    def abort(self) -> None:
        """Stop at once, dropping running jobs (an interrupt); default :meth:`close`."""
        self.close()

    def __enter__(self) -> JobExecutor:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, *exc: object) -> None:
        if exc_type is not None and not issubclass(exc_type, Exception):
            self.abort()
        else:
            self.close()

    def _submit(self, job: Job) -> Future[ComputedJob]:
        # A refused submission (pool broken beyond repair, scheduler gone)
        # counts as a failed attempt of that job, not as the sweep's end.
        try:
            return self.submit(job)
        except Exception as e:
            fut: Future[ComputedJob] = Future()
            fut.set_exception(e)
            return fut

    def map_unordered(self, jobs: Iterable[Job], *, retries: int = 0) -> Iterator[JobRun]:
        """Run ``jobs`` (consumed lazily); yield each one's :class:`JobRun` as it finishes.

        A job whose future raises (an exception in the job, a dead worker,
        a lost connection) is resubmitted up to ``retries`` more times and
        then yielded with ``result=None``; the other jobs carry on.
        """
        if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
            raise ValueError(f"retries must be an integer >= 0, got {retries!r}")
        todo = iter(jobs)
        pending: dict[Future[ComputedJob], tuple[Job, list[str]]] = {}

        def fill() -> None:
            while self.capacity is None or len(pending) < self.capacity:
                job = next(todo, None)
                if job is None:
                    return
                pending[self._submit(job)] = (job, [])

        try:
            fill()
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    job, errors = pending.pop(fut)
                    try:
                        result = fut.result()
                    except Exception as e:
                        errors.append(_describe(e))
                        if len(errors) <= retries:
                            pending[self._submit(job)] = (job, errors)
                        else:
                            yield JobRun(job, None, tuple(errors))
                        continue
                    yield JobRun(job, result, tuple(errors))
                fill()
        finally:
            for fut in pending:
                fut.cancel()


class InProcessExecutor(JobExecutor):
    """Runs each job in this process, when submitted."""

    name = "in-process"
    capacity = 1  # so that results are yielded (and written) one by one

    def submit(self, job: Job) -> Future[ComputedJob]:
        """Run ``job`` now; the returned future is already done."""
        fut: Future[ComputedJob] = Future()
        try:
            fut.set_result(compute_job(job))
        except Exception as e:
            fut.set_exception(e)
        return fut


_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def single_thread_env() -> dict[str, str]:
    """The BLAS/OpenMP thread variables for workers: ``"1"`` unless set in this environment."""
    return {k: os.environ.get(k, "1") for k in _THREAD_VARS}


@contextmanager
def _single_threaded_children() -> Iterator[None]:
    # One evaluation is a chain of small FFTs and matrix products; BLAS
    # threads only contend with the other workers for the cores (measured:
    # 4.6 ms per evaluation with one thread, 19 ms with the default). The
    # variables must be set before a worker imports numpy, i.e. at spawn;
    # values the user set explicitly are kept.
    saved = {k: os.environ.get(k) for k in _THREAD_VARS}
    os.environ.update(single_thread_env())
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _watch_parent() -> None:
    # The sentinel of multiprocessing's parent handle reads EOF once the
    # client (or, for forkserver, the server that dies with it) is gone,
    # also if that happened before this worker finished starting: a check
    # of os.getppid() against its value at start-up would miss that case.
    parent = multiprocessing.parent_process()
    while parent is not None:
        if not parent.is_alive():
            os._exit(1)  # orphaned: the sweep that wanted this result is gone
        time.sleep(PARENT_POLL_SECONDS)


def _worker_init(fingerprints: dict | None = None) -> None:
    # Ctrl-C reaches the whole foreground process group; the client handles
    # it and stops the workers, which must not print tracebacks of their own.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # The client's module fingerprints: a worker re-parses only a module that
    # changed since. Parsing the result-code modules costs about 0.16 s, which
    # every worker paid before writing its first result.
    if fingerprints:
        seed_fingerprints(fingerprints)
    threading.Thread(target=_watch_parent, daemon=True, name="fosp-parent-watch").start()


class ProcessPoolJobExecutor(JobExecutor):
    """A local process pool of ``workers`` processes, each with one BLAS thread.

    Parameters
    ----------
    workers : int
        Worker processes, >= 1.
    context : {"spawn", "forkserver"}
        Start method; both start workers without copying this process's
        threads or state.

    Notes
    -----
    The thread variables (:func:`single_thread_env`) are set in this
    process's environment from the first submission until :meth:`close`,
    because the pool starts its workers lazily. A worker that dies breaks a
    :class:`~concurrent.futures.ProcessPoolExecutor` for good: its jobs fail
    with ``BrokenProcessPool`` (and are retried by :meth:`map_unordered`),
    and the next submission starts a fresh pool. Each worker exits within
    :data:`PARENT_POLL_SECONDS` of its parent's death, however the parent died.
    """

    def __init__(self, workers: int, context: str = "spawn") -> None:
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
        if context not in ("spawn", "forkserver"):
            raise ValueError(f"context must be 'spawn' or 'forkserver', got {context!r}")
        self.workers, self.context = workers, context
        # Enough queued to keep every worker busy, few enough that jobs are
        # claimed (and generated) only shortly before they run.
        self.capacity = 2 * workers
        self.name = f"process pool ({workers} workers, {context})"
        self._pool: ProcessPoolExecutor | None = None
        self._env: ExitStack | None = None
        #: Hash the result code here before the workers start, and give them
        #: the fingerprints (each worker needs them for its first result).
        self.seed_workers = True

    def _start(self) -> ProcessPoolExecutor:
        if self._env is None:
            self._env = ExitStack()
            self._env.enter_context(_single_threaded_children())
        ctx = multiprocessing.get_context(self.context)
        if self.seed_workers:
            code_version()  # fills the fingerprints the workers start with
        self._pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=ctx,
                                         initializer=_worker_init,
                                         initargs=(known_fingerprints(),))
        return self._pool

    def submit(self, job: Job) -> Future[ComputedJob]:
        """Queue ``job`` on the pool (restarting it if a worker died)."""
        pool = self._pool or self._start()
        try:
            return _detached(pool.submit(compute_job, job))
        except BrokenProcessPool:
            pool.shutdown(wait=False, cancel_futures=True)
            return _detached(self._start().submit(compute_job, job))

    def _restore_env(self) -> None:
        if self._env is not None:
            self._env.close()
            self._env = None

    def close(self) -> None:
        """Cancel queued jobs, wait for running ones, stop the workers, restore the environment."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
        self._restore_env()

    def abort(self) -> None:
        """Kill the workers now (their running jobs are lost) and restore the environment."""
        pool, self._pool = self._pool, None
        if pool is not None:
            # Python 3.11's pool has no public way to stop running work;
            # its process table is the only handle on the workers.
            for p in list(getattr(pool, "_processes", {}).values()):
                if p.is_alive():
                    p.kill()
            # Not cancel_futures: the pool, now broken, fails every queued
            # future itself, and in Python 3.11 its thread dies (leaving the
            # other futures pending, and a traceback) on one already cancelled.
            manager = getattr(pool, "_executor_manager_thread", None)  # shutdown drops it
            pool.shutdown(wait=False)
            # Let its thread finish closing the pool's pipes now: in Python
            # 3.11 the interpreter's exit handler writes to one of them, and
            # fails ("Bad file descriptor") if that thread closes it meanwhile.
            if manager is not None:
                manager.join(ABORT_JOIN_SECONDS)
        self._restore_env()


class SharedPoolExecutor(JobExecutor):
    """Jobs' GAs in threads of this process, their simulations in ``workers`` processes.

    A :class:`ProcessPoolJobExecutor` gives each worker whole jobs, so a sweep
    of 9 jobs on 2 workers runs in 5 rounds and its last job runs alone, one
    core idle. Here every job in flight sends each population (in parts of
    at most :data:`fosp_utils.exact.CHUNK` designs,
    :func:`fosp_utils.objectives.simulations_on`) to one shared pool, so the
    workers stay busy until the last population, and a single job uses
    every core. The GA steps (a few ms per generation) run here, in one
    thread per job.

    Parameters
    ----------
    workers : int
        Worker processes, >= 1; each has one BLAS thread.
    context : {"spawn", "forkserver"}
        Start method of the workers.
    in_flight : int or None
        Jobs run at once (their GA threads); default ``max(16, 4 * workers)``,
        enough that the jobs of a small sweep all progress together.

    Notes
    -----
    Results are the same bit for bit as with any other executor: a design's
    scores do not depend on the batch it was simulated in. Jobs whose engine
    is not in :data:`THREAD_SAFE_ENGINES` (nsga2 rebinds DEAP's random
    module) and objectives that simulate nothing (the test problems) run as
    whole jobs in the workers, as with :class:`ProcessPoolJobExecutor`. A
    worker that dies breaks the pool: the jobs whose populations were in it
    fail (and are retried by :meth:`map_unordered`) and the next population
    starts a fresh pool. An interrupted sweep loses the jobs in flight, up to
    ``in_flight`` of them.
    """

    def __init__(self, workers: int, context: str = "spawn", in_flight: int | None = None) -> None:
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
        if context not in ("spawn", "forkserver"):
            raise ValueError(f"context must be 'spawn' or 'forkserver', got {context!r}")
        if in_flight is None:
            in_flight = max(16, 4 * workers)
        if isinstance(in_flight, bool) or not isinstance(in_flight, int) or in_flight < 1:
            raise ValueError(f"in_flight must be an integer >= 1, got {in_flight!r}")
        self.workers, self.context, self.capacity = workers, context, in_flight
        self.name = (f"shared process pool ({workers} workers, {context}; "
                     f"up to {in_flight} jobs' GAs in threads here)")
        self._procs = ProcessPoolJobExecutor(workers, context)
        # Its workers mostly score populations; this process writes the
        # results and hashes the code meanwhile, not before they start.
        self._procs.seed_workers = False
        self._threads: ThreadPoolExecutor | None = None
        self._restart = threading.Lock()
        self._active = 0  # jobs whose GA runs in a thread here
        self._closed = False

    def submit(self, job: Job) -> Future[ComputedJob]:
        """Start ``job``: its GA in a thread here, or the whole job in a worker (see Notes)."""
        if job.settings.engine not in THREAD_SAFE_ENGINES or not job_simulates(job):
            return _detached(_Populations(self).submit(compute_job, job))
        if self._threads is None:
            self._threads = ThreadPoolExecutor(self.capacity, thread_name_prefix="fosp-ga")
            # Each result document carries the code hash (0.16 s to compute):
            # compute it now, while the workers start, not when the first
            # jobs end together.
            threading.Thread(target=code_version, name="fosp-code-hash", daemon=True).start()
        return self._threads.submit(self._run, job)

    def _run(self, job: Job) -> ComputedJob:
        from fosp_utils.objectives import simulations_on

        with self._restart:
            self._active += 1
        try:
            with simulations_on(_Populations(self)):
                return compute_job(job)
        finally:
            with self._restart:
                self._active -= 1

    def parts(self, m: int) -> int:
        """Tasks to split a population of ``m`` designs into.

        One while at least as many jobs run as there are workers (each task
        costs this process some pickling and thread hand-offs); else parts of
        at most :data:`fosp_utils.exact.CHUNK` designs, so that the last jobs
        of a sweep, or a sweep of one job, use every worker.
        """
        from fosp_utils.exact import CHUNK

        if self._active >= self.workers:
            return 1
        return min(self.workers, -(-m // CHUNK))

    def _pool(self) -> ProcessPoolExecutor:
        with self._restart:
            if self._closed:
                raise RuntimeError("the executor is closed")
            return self._procs._pool or self._procs._start()

    def _restart_pool(self, broken: ProcessPoolExecutor) -> ProcessPoolExecutor:
        with self._restart:
            if self._closed:
                raise RuntimeError("the executor is closed")
            if self._procs._pool is broken:  # not restarted by another thread already
                broken.shutdown(wait=False, cancel_futures=True)
                self._procs._pool = None
            return self._procs._pool or self._procs._start()

    def close(self) -> None:
        """Wait for the jobs in flight, then stop the workers and restore the environment."""
        if self._threads is not None:
            self._threads.shutdown(wait=True, cancel_futures=True)
            self._threads = None
        with self._restart:
            self._closed = True
        self._procs.close()

    def abort(self) -> None:
        """Kill the workers now; the jobs in flight fail at their next population."""
        with self._restart:
            self._closed = True  # no GA thread may start a fresh pool
        self._procs.abort()
        if self._threads is not None:
            self._threads.shutdown(wait=False, cancel_futures=True)
            self._threads = None


def _detached(inner: Future[ComputedJob]) -> Future[ComputedJob]:
    """A future that follows ``inner`` but whose cancellation leaves ``inner`` alone.

    Python 3.11's process pool, when it breaks, sets an exception on every
    queued future and raises (in its own thread, printing a traceback) if
    one of them was cancelled: which is what :meth:`JobExecutor.map_unordered`
    does to queued jobs on an interrupt.
    """
    outer: Future[ComputedJob] = Future()

    def relay(f: Future[ComputedJob]) -> None:
        try:
            if f.cancelled():
                outer.cancel()
            elif (e := f.exception()) is not None:
                outer.set_exception(e)
            else:
                outer.set_result(f.result())
        except InvalidStateError:  # outer was cancelled meanwhile
            pass

    inner.add_done_callback(relay)
    return outer


class _Populations(Executor):
    """What a job's objective submits its populations to: the shared pool, restarted if broken."""

    def __init__(self, owner: SharedPoolExecutor) -> None:
        self._owner = owner
        self.parts = owner.parts

    def submit(self, fn, /, *args, **kwargs):  # type: ignore[no-untyped-def, override]
        pool = self._owner._pool()
        try:
            return pool.submit(fn, *args, **kwargs)
        except BrokenProcessPool:
            return self._owner._restart_pool(pool).submit(fn, *args, **kwargs)
