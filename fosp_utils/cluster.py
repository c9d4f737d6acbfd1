"""Run sweep jobs on a dask.distributed cluster: ``sweep --scheduler ADDRESS``.

This module is the only one that imports dask and distributed; the sweep
CLI imports it only when ``--scheduler`` is given, so ``import fosp_utils``
and the default (process-pool) sweep work without them.

What travels. To a worker goes one task per job: the pickled
:class:`~fosp_utils.experiment.Job` (numbers and strings: chi, seed index, GA
settings, bounds, plant, scenario) and a *reference* to
:func:`fosp_utils.executors.compute_job`. No code is shipped: the worker imports
``fosp_utils`` from its own environment, which must therefore be the same
package and lock as the client's (:meth:`DaskExecutor.check` refuses the
sweep otherwise). Back comes the job's result document; the client checks
its code and package versions and writes the file itself, atomically.
Workers never touch the result tree, so it needs no shared file system.

Failures. Dask reruns a task whose worker died up to the scheduler's
``distributed.scheduler.allowed-failures`` times (3 by default on a
scheduler you start yourself) and then raises ``KilledWorker``; the sweep
then resubmits the job up to ``--retries`` times more. The local cluster of
:func:`start_local_cluster` sets ``allowed-failures`` to 0, so that
``--retries`` alone bounds the attempts. Tasks queued on a worker that dies
count as attempts too.
"""

from __future__ import annotations

import itertools
import threading
import uuid
from concurrent.futures import Future

import dask
import distributed
from distributed.protocol.compression import get_compression_settings

from fosp_utils.executors import ComputedJob, JobExecutor, compute_job, single_thread_env
from fosp_utils.experiment import Job
from fosp_utils.store import code_version, package_versions

__all__ = [
    "LOCAL_CLUSTER",
    "ClusterError",
    "DaskExecutor",
    "start_local_cluster",
    "connect",
    "worker_facts",
]

#: ``--scheduler`` value that starts a :class:`distributed.LocalCluster` here.
LOCAL_CLUSTER = "local-cluster"


class ClusterError(RuntimeError):
    """The cluster cannot run the sweep: unreachable, or its workers would write other results."""


def worker_facts() -> dict[str, object]:
    """What a worker would write into a result file, and whether it compresses messages.

    Run on each worker by :meth:`DaskExecutor.check`.
    """
    return {
        "code": code_version(),
        "packages": package_versions(),
        "compression": get_compression_settings("distributed.comm.compression"),
    }


def start_local_cluster(workers: int, *, allowed_failures: int = 0) -> distributed.LocalCluster:
    """A :class:`distributed.LocalCluster` for sweeps: ``workers`` processes of one thread.

    Parameters
    ----------
    workers : int
        Worker processes, >= 1.
    allowed_failures : int
        Worker deaths a task may cause before the scheduler gives up on it
        with ``KilledWorker`` (dask's default is 3); 0 leaves retries to the sweep.

    Notes
    -----
    The scheduler and workers listen on free ports of 127.0.0.1 only and
    run no dashboard. Each worker process starts with ``OMP_NUM_THREADS``,
    ``OPENBLAS_NUM_THREADS`` and ``MKL_NUM_THREADS`` set to 1 (unless set
    in this environment), passed explicitly as the nannies' ``env``: the
    same rule as the process pool, and independent of the
    ``distributed.nanny.pre-spawn-environ`` default that does the same.
    """
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    if isinstance(allowed_failures, bool) or not isinstance(allowed_failures, int) or (
        allowed_failures < 0
    ):
        raise ValueError(f"allowed_failures must be an integer >= 0, got {allowed_failures!r}")
    # The scheduler reads this setting once, when it is created.
    with dask.config.set({"distributed.scheduler.allowed-failures": allowed_failures}):
        return distributed.LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
            # Without a dashboard the scheduler still serves its health and
            # metrics routes, by default on port 8787: a free loopback port
            # instead, so that two local clusters never collide.
            scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
            env=single_thread_env(),
        )


class DaskExecutor(JobExecutor):
    """Runs jobs as tasks of a :class:`distributed.Client`.

    Parameters
    ----------
    client : distributed.Client
    cluster : distributed.LocalCluster, optional
        A cluster to close with the executor (the one :func:`connect` started).
    close_client : bool
        Close ``client`` in :meth:`close` (default: only if ``cluster`` is given).
    """

    def __init__(self, client: distributed.Client, *,
                 cluster: distributed.LocalCluster | None = None,
                 close_client: bool | None = None) -> None:
        self.client = client
        self._cluster = cluster
        self._close_client = cluster is not None if close_client is None else close_client
        self.name = f"dask {client.scheduler.address}"
        # Every attempt gets its own key: resubmitting under the old key
        # would hand back the old, failed task.
        self._prefix = f"fosp-sweep-{uuid.uuid4().hex[:8]}"
        self._count = itertools.count()
        self._live: dict[str, distributed.Future] = {}
        self._lock = threading.Lock()

    def submit(self, job: Job) -> Future[ComputedJob]:
        """Submit ``compute_job(job)`` as a task; the result is fetched when it is done."""
        key = f"{self._prefix}-{job.tag}-{job.filename}-{next(self._count)}"
        task = self.client.submit(compute_job, job, key=key, pure=False)
        out: Future[ComputedJob] = Future()
        out.set_running_or_notify_cancel()
        with self._lock:
            self._live[key] = task

        def transfer(t: distributed.Future) -> None:
            # Runs in distributed's callback thread, where blocking on the
            # result (fetched from the worker) is allowed.
            try:
                out.set_result(t.result())
            except Exception as e:
                out.set_exception(e)
            except BaseException as e:  # asyncio.CancelledError: the task was cancelled
                out.set_exception(RuntimeError(f"task {key} was cancelled ({e!r})"))
            finally:
                with self._lock:
                    self._live.pop(key, None)  # releases the task on the scheduler

        task.add_done_callback(transfer)
        return out

    def check(self, code: dict[str, str], packages: dict[str, str]) -> None:
        """Refuse workers with other code or packages, or that compress messages.

        Workers that join later are not checked here; their documents are
        checked one by one on arrival (see :func:`fosp_utils.sweep.run_sweep`).

        Raises
        ------
        ClusterError
            If a worker cannot import ``fosp_utils.cluster``, has other
            code or package versions, or compresses messages.
        """
        try:
            facts = self.client.run(worker_facts)
        except Exception as e:
            raise ClusterError(
                f"the workers could not report their versions ({type(e).__name__}: {e}); "
                "they need the same fosp_utils and environment.lock as this machine"
            ) from e
        other = {a: f for a, f in facts.items()
                 if f["code"] != code or f["packages"] != packages}
        if other:
            lines = "\n".join(f"  {a}: code {f['code']}, packages {f['packages']}"
                              for a, f in sorted(other.items()))
            raise ClusterError(
                f"{len(other)} worker(s) run other code or packages than this client "
                f"(code {code}, packages {packages}):\n{lines}\n"
                "install the same fosp_utils and environment.lock on the workers"
            )
        compressing = sorted(a for a, f in facts.items() if f["compression"])
        if compressing:
            # Compression samples each large message with the process-wide
            # `random` state, the same one DEAP's operators draw from while
            # the next job runs: results would depend on message timing.
            raise ClusterError(
                f"worker(s) {', '.join(compressing)} compress messages; start them with "
                "distributed.comm.compression set to False (DASK_DISTRIBUTED__COMM__COMPRESSION"
                "=False), the default"
            )

    def close(self) -> None:
        """Cancel outstanding tasks; close the client and cluster if this executor owns them."""
        with self._lock:
            live = list(self._live.values())
        if live and self.client.status == "running":
            self.client.cancel(live)
        if self._close_client:
            self.client.close()
        if self._cluster is not None:
            self._cluster.close()


def connect(scheduler: str, *, workers: int = 2, timeout: float = 30.0) -> DaskExecutor:
    """Executor for ``--scheduler``: a scheduler address or :data:`LOCAL_CLUSTER`.

    Parameters
    ----------
    scheduler : str
        ``tcp://HOST:PORT`` of a running ``dask scheduler``, or
        ``"local-cluster"`` to start :func:`start_local_cluster` here.
    workers : int
        Worker processes of the local cluster (ignored for an address).
    timeout : float
        Seconds to wait for the scheduler to answer.

    Returns
    -------
    DaskExecutor
        It owns (and closes) its client, and the local cluster if one was started.

    Raises
    ------
    ClusterError
        If the scheduler cannot be reached.
    """
    if scheduler == LOCAL_CLUSTER:
        cluster = start_local_cluster(workers)
        try:
            client = distributed.Client(cluster, timeout=timeout)
        except BaseException:
            cluster.close()
            raise
        return DaskExecutor(client, cluster=cluster)
    try:
        client = distributed.Client(scheduler, timeout=timeout)
    except (OSError, TimeoutError, ValueError) as e:
        raise ClusterError(f"cannot reach the dask scheduler at {scheduler!r} "
                           f"({type(e).__name__}: {e})") from e
    return DaskExecutor(client, close_client=True)
