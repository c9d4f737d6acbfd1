"""Command line: ``python -m fosp_utils <command> [options]``.

Commands are registered in :data:`COMMANDS` (name -> (add_arguments, run)),
so a new one is one function pair and one dictionary entry.

``sweep``
    Run the MO-GA sweep over chi (default: the paper's experiment, chi in
    {0.2, ..., 1.8}, one seed, the paper's plant and scenario) into
    ``results/``; see :mod:`fosp_utils.sweep`. Jobs run on a local process
    pool, or with ``--scheduler`` on a dask.distributed cluster
    (:mod:`fosp_utils.cluster`). Every argument is checked before anything
    runs. The exit status is 0 when every job has its file, 1 when some job
    failed every attempt (listed on stderr with its configuration), 2 for a
    bad configuration or output folder, 130 after SIGINT (Ctrl-C) and 143
    after SIGTERM; an interrupted sweep keeps the files of its finished jobs
    and resumes when run again.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from fosp_utils import cli_export, cli_identify, cli_tune
from fosp_utils.experiment import MAX_SEED_INDEX, MAX_SEEDS

__all__ = ["main", "build_parser", "COMMANDS", "LIMITS"]

#: Upper bounds of the sweep's counts (documented in ``sweep --help``); the
#: seed bounds are the job grid's own.
LIMITS = {"seeds": MAX_SEEDS, "first_seed": MAX_SEED_INDEX, "workers": 1024, "retries": 100,
          "pop": 100_000, "gens": 100_000}


def _floats(text: str, names: Sequence[str]) -> dict[str, float]:
    parts = text.split(",")
    if len(parts) != len(names):
        raise argparse.ArgumentTypeError(f"expected {','.join(names)} (got {text!r})")
    try:
        return {n: float(p) for n, p in zip(names, parts, strict=True)}
    except ValueError:
        msg = f"expected numbers {','.join(names)}, got {text!r}"
        raise argparse.ArgumentTypeError(msg) from None


def _plant(text: str) -> dict[str, float]:
    return _floats(text, ("K", "T", "n"))


def _add_sweep(p: argparse.ArgumentParser) -> None:
    from fosp_utils.experiment import METHODS, OBJECTIVES, PAPER_CHIS
    from fosp_utils.models import Plant
    from fosp_utils.moga import ENGINES, MUTATIONS, PAPER_SETTINGS
    from fosp_utils.scenario import PAPER_SCENARIO as S

    L = LIMITS
    p.formatter_class = argparse.RawDescriptionHelpFormatter
    p.epilog = "objectives:\n" + "\n".join(
        f"  {e.name}{' (' + ', '.join(e.aliases) + ')' if e.aliases else ''}: {e.summary}"
        for e in OBJECTIVES.values())
    p.add_argument("--chi", type=float, nargs="+", default=list(PAPER_CHIS), metavar="X",
                   help="predictor orders (default: 0.2 0.4 ... 1.8)")
    p.add_argument("--seeds", type=int, default=1, metavar="N",
                   help=f"replicates per chi, seed indices FIRST..FIRST+N-1 (default 1, "
                        f"at most {L['seeds']})")
    p.add_argument("--first-seed", type=int, default=0, metavar="FIRST",
                   help=f"first seed index (default 0, at most {L['first_seed']})")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="worker processes of the local pool or of --scheduler local-cluster "
                        f"(default: all cores, at most {L['workers']}); not allowed with a "
                        "scheduler address")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run the jobs on a dask.distributed cluster: a scheduler address "
                        "(tcp://HOST:8786, tls://HOST:8786) or 'local-cluster' for a "
                        "LocalCluster on this machine")
    p.add_argument("--retries", type=int, default=2, metavar="N",
                   help=f"resubmissions of a job that failed or lost its worker (default 2, "
                        f"at most {L['retries']})")
    p.add_argument("--out", default="results", metavar="DIR",
                   help="result root directory, a writable folder or one that can be "
                        "created (default results/)")
    p.add_argument("--engine", choices=sorted(ENGINES), default=PAPER_SETTINGS.engine)
    p.add_argument("--pop", type=int, default=PAPER_SETTINGS.pop_size, metavar="N",
                   help=f"population size (default 30, at most {L['pop']})")
    p.add_argument("--gens", type=int, default=PAPER_SETTINGS.generations, metavar="N",
                   help=f"generations (default 20, at most {L['gens']})")
    p.add_argument("--method", choices=METHODS, default="exact",
                   help="simulation method (default exact)")
    p.add_argument("--approx", default=None, metavar="METHOD[:WB:WH[:ORDER]]",
                   help="with --method approx: how the fractional blocks are approximated, "
                        "e.g. oustaloup:1e-3:1e3:5 (Oustaloup, N = 5 on [1e-3, 1e3] rad/s, "
                        "FOMCON's default) or fit; default: the simulator's default fit. "
                        "Stored in each job's configuration")
    p.add_argument("--mutation", choices=sorted(MUTATIONS), default=PAPER_SETTINGS.mutation,
                   help="gamultiobj mutation operator (default adaptfeasible)")
    p.add_argument("--mutation-rate", type=float, default=PAPER_SETTINGS.mutation_rate,
                   metavar="P", help="per-gene rate of --mutation uniform (default 0.05)")
    names = sorted({n for e in OBJECTIVES.values() for n in (e.name, *e.aliases)})
    p.add_argument("--objective", choices=names, default="evaluate",
                   help="what the GA minimises (default evaluate, the paper's problem; "
                        "see the list below)")
    g = Plant()
    p.add_argument("--plant", type=_plant, default=None, metavar="K,T,N",
                   help=f"plant K/(Ts+1)^N (default the paper's {g.K:g},{g.T:g},{g.n:g})")
    p.add_argument("--model", type=_plant, default=None, metavar="K,T,N",
                   help="the predictor's model of the plant (default: the plant itself)")
    for flag, field, unit in (("--t-r", "t_r", " s"), ("--r", "r", ""), ("--t-d", "t_d", " s"),
                              ("--d", "d", ""), ("--t-end", "t_end", " s"),
                              ("--dt", "dt", " s")):
        what = {"t_r": "set-point step time", "r": "set-point step size",
                "t_d": "input-disturbance step time", "d": "input-disturbance step size",
                "t_end": "horizon", "dt": "time step"}[field]
        p.add_argument(flag, type=float, default=getattr(S, field), dest=field,
                       metavar="X" if not unit else "SEC",
                       help=f"scenario: {what} (default {getattr(S, field):g}{unit})")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def parse_approx(text: str | None) -> object:
    """``--approx METHOD[:WB:WH[:ORDER]]`` as a :class:`fosp_utils.approx.ApproxSettings`.

    ``None`` gives ``None`` (the simulator's default). Raises ValueError
    naming ``--approx`` on a malformed value.
    """
    from fosp_utils.approx import ApproxSettings

    if text is None:
        return None
    parts = text.split(":")
    if len(parts) not in (1, 3, 4) or not parts[0]:
        raise ValueError(f"--approx must be METHOD[:WB:WH[:ORDER]], got {text!r}")
    kw: dict[str, object] = {"method": parts[0]}
    try:
        if len(parts) >= 3:
            kw["wb"], kw["wh"] = float(parts[1]), float(parts[2])
        if len(parts) == 4:
            kw["order"] = int(parts[3])
    except ValueError:
        raise ValueError(f"--approx must be METHOD[:WB:WH[:ORDER]] with numbers WB, WH "
                         f"(rad/s) and an integer ORDER, got {text!r}") from None
    try:
        return ApproxSettings(**kw)  # type: ignore[arg-type]
    except ValueError as e:
        raise ValueError(f"--approx {text}: {e}") from None


def _count(name: str, value: int, lo: int) -> None:
    hi = LIMITS[name]
    if not lo <= value <= hi:
        raise ValueError(f"--{name.replace('_', '-')} must be in [{lo}, {hi}], got {value}")


def _check_out(out: str) -> Path:
    """``--out`` as a path, if it is a writable folder or one that can be created."""
    if not out.strip():
        raise ValueError("--out must name a folder, got an empty string")
    path = Path(out)
    if os.path.islink(path) and not path.exists():
        raise ValueError(f"--out {out}: a dangling symbolic link")
    if path.exists():
        if not path.is_dir():
            raise ValueError(f"--out {out}: exists and is not a folder")
        if not os.access(path, os.W_OK | os.X_OK):
            raise ValueError(f"--out {out}: folder is not writable")
        return path
    parent = path.absolute().parent
    while not parent.exists():
        if os.path.islink(parent):
            raise ValueError(f"--out {out}: {parent} is a dangling symbolic link")
        parent = parent.parent
    if not parent.is_dir():
        raise ValueError(f"--out {out}: cannot be created, {parent} is not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ValueError(f"--out {out}: cannot be created, {parent} is not writable")
    return path


class _Stop(KeyboardInterrupt):
    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


def _raise_stop(signum: int, frame: object) -> None:
    raise _Stop(signum)


def _run_sweep(args: argparse.Namespace) -> int:
    from fosp_utils.experiment import job_grid
    from fosp_utils.models import Plant
    from fosp_utils.moga import GASettings
    from fosp_utils.scenario import Scenario
    from fosp_utils.sweep import SweepInterrupted, run_sweep

    _count("seeds", args.seeds, 1)
    _count("first_seed", args.first_seed, 0)
    _count("retries", args.retries, 0)
    _count("pop", args.pop, 1)
    _count("gens", args.gens, 0)
    if args.workers is not None:
        _count("workers", args.workers, 1)
    out = _check_out(args.out)
    settings = GASettings(engine=args.engine, pop_size=args.pop, generations=args.gens,
                          mutation=args.mutation, mutation_rate=args.mutation_rate)
    plant = Plant(**args.plant) if args.plant else Plant()
    model = Plant(**args.model) if args.model else None
    scenario = Scenario(t_r=args.t_r, r=args.r, t_d=args.t_d, d=args.d, t_end=args.t_end,
                        dt=args.dt)
    approx = parse_approx(args.approx)
    if approx is not None and args.method != "approx":
        raise ValueError("--approx needs --method approx")
    jobs = job_grid(args.chi, args.seeds, first_seed=args.first_seed, settings=settings,
                    method=args.method, objective=args.objective, plant=plant, model=model,
                    scenario=scenario, approx=approx)
    first = next(iter(jobs))
    workers = args.workers if args.workers is not None else os.cpu_count() or 1
    # SIGTERM, like Ctrl-C, stops the sweep with its finished jobs saved.
    previous = {s: signal.signal(s, _raise_stop) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        if args.scheduler is None:
            report = run_sweep(jobs, out, workers=workers,
                               progress=not args.no_progress, in_process=False,
                               retries=args.retries)
        else:
            status = _on_cluster(args, jobs, out, workers)
            if isinstance(status, int):
                return status
            report = status
    except SweepInterrupted as e:
        name = signal.Signals(e.signum).name
        written = sum(o.status in ("computed", "stale", "rejected") for o in e.report.outcomes)
        print(f"python -m fosp_utils sweep: interrupted by {name}; {written} jobs written "
              f"in this run are saved in {first.path(out).parent}; rerun the same command to "
              "resume", file=sys.stderr)
        return 128 + e.signum
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
    rate = report.n_evaluations / report.seconds if report.seconds > 0 else 0.0
    failed = report.count("failed")
    n = len(report.outcomes)
    print(
        f"{n} jobs: {report.count('computed')} computed, {report.count('cached')} cached, "
        f"{report.count('stale')} stale, {report.count('rejected')} rejected, {failed} failed; "
        f"{report.n_evaluations} evaluations in {report.seconds:.1f} s ({rate:.0f}/s); "
        f"results in {first.path(out).parent}",
        file=sys.stderr,
    )
    if failed:
        rest = "; the others have their files" if failed < n else ""
        print(f"{report.failure_summary()}\n{failed} of {n} jobs failed{rest}. "
              f"Rerun the same command to retry only the failed ones "
              f"(tracebacks in {out / 'sweep.log'}).", file=sys.stderr)
        return 1
    return 0


def _on_cluster(args: argparse.Namespace, jobs: object, out: Path, workers: int) -> object:
    from fosp_utils.sweep import run_sweep

    # Imported only here: dask and distributed are needed for --scheduler only.
    try:
        from fosp_utils.cluster import LOCAL_CLUSTER, ClusterError, connect
    except ImportError as e:
        print(f"python -m fosp_utils sweep: error: --scheduler needs the dask and "
              f"distributed packages of environment.lock ({e})", file=sys.stderr)
        return 2
    if args.workers is not None and args.scheduler != LOCAL_CLUSTER:
        raise ValueError("--workers applies to the local pool and to --scheduler "
                         "local-cluster; a cluster's workers are those started on it")
    try:
        with connect(args.scheduler, workers=workers) as ex:
            return run_sweep(jobs, out, executor=ex,  # type: ignore[arg-type]
                             progress=not args.no_progress, retries=args.retries)
    except ClusterError as e:
        print(f"python -m fosp_utils sweep: error: {e}", file=sys.stderr)
        return 2


#: Sub-commands: name -> (add its arguments, run it and return the exit status).
COMMANDS: dict[str, tuple[Callable[[argparse.ArgumentParser], None],
                          Callable[[argparse.Namespace], int]]] = {
    "sweep": (_add_sweep, _run_sweep),
    "identify": (cli_identify.add_arguments, cli_identify.run),
    "export": (cli_export.add_arguments, cli_export.run),
    "tune": (cli_tune.add_arguments, cli_tune.run),
}


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with one sub-parser per command."""
    parser = argparse.ArgumentParser(prog="python -m fosp_utils",
                                     description="fosp_utils command line")
    sub = parser.add_subparsers(dest="command", required=True, metavar="command")
    for name, (add, _) in COMMANDS.items():
        add(sub.add_parser(name, help=(COMMAND_HELP.get(name, ""))))
    return parser


COMMAND_HELP = {"sweep": "MO-GA sweep over chi (the paper's Sec. 4 experiment)",
                "identify": cli_identify.HELP, "export": cli_export.HELP,
                "tune": cli_tune.HELP}


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status (2 for a bad configuration)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return COMMANDS[args.command][1](args)
    except ValueError as e:
        parser.exit(2, f"{parser.prog} {args.command}: error: {e}\n")


if __name__ == "__main__":
    status = main()
    if status > 128:
        # Interrupted (SIGINT, SIGTERM): every finished job is saved and the
        # workers were killed. Python 3.11's exit handlers for a killed
        # process pool race with the pool's own thread (a write to a pipe it
        # is closing, "Bad file descriptor"), and can wait for ever on a
        # child caught half-started (seen in CI runs: the message printed,
        # then a traceback or a hang). So leave at once, after
        # multiprocessing's own clean-up of its semaphores (finalizers of
        # priority >= 0; the queue threads' joins, which can block, have
        # negative priority). Orphaned workers stop by themselves.
        from multiprocessing import util

        sys.stdout.flush()
        sys.stderr.flush()
        util._run_finalizers(0)
        os._exit(status)
    sys.exit(status)
