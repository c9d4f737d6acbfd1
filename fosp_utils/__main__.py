"""Command line: ``python -m fosp_utils <command> [options]``.

Commands are registered in :data:`COMMANDS` (name -> (add_arguments, run)),
so a new one is one function pair and one dictionary entry.

``sweep``
    Run the MO-GA sweep over chi (default: the paper's experiment, chi in
    {0.2, ..., 1.8}, one seed) into ``results/``; see :mod:`fosp_utils.sweep`.
    Jobs run on a local process pool, or with ``--scheduler`` on a
    dask.distributed cluster (:mod:`fosp_utils.cluster`). The exit status is
    0 when every job has its file, 1 when some job failed every attempt
    (listed on stderr with its configuration), 2 for a bad configuration.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from fosp_utils import cli_export, cli_identify

__all__ = ["main", "build_parser", "COMMANDS"]


def _add_sweep(p: argparse.ArgumentParser) -> None:
    from fosp_utils.moga import ENGINES, MUTATIONS, PAPER_SETTINGS
    from fosp_utils.sweep import METHODS, OBJECTIVES, PAPER_CHIS

    p.add_argument("--chi", type=float, nargs="+", default=list(PAPER_CHIS), metavar="X",
                   help="predictor orders (default: 0.2 0.4 ... 1.8)")
    p.add_argument("--seeds", type=int, default=1, metavar="N",
                   help="replicates per chi, seed indices FIRST..FIRST+N-1 (default 1)")
    p.add_argument("--first-seed", type=int, default=0, metavar="FIRST",
                   help="first seed index (default 0)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="worker processes of the local pool or of --scheduler local-cluster "
                        "(default: all cores); not allowed with a scheduler address")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run the jobs on a dask.distributed cluster: a scheduler address "
                        "(tcp://HOST:8786) or 'local-cluster' for a LocalCluster on this machine")
    p.add_argument("--retries", type=int, default=2, metavar="N",
                   help="resubmissions of a job that failed or lost its worker (default 2)")
    p.add_argument("--out", default="results", metavar="DIR",
                   help="result root directory (default results/)")
    p.add_argument("--engine", choices=sorted(ENGINES), default=PAPER_SETTINGS.engine)
    p.add_argument("--pop", type=int, default=PAPER_SETTINGS.pop_size, metavar="N",
                   help="population size (default 30)")
    p.add_argument("--gens", type=int, default=PAPER_SETTINGS.generations, metavar="N",
                   help="generations (default 20)")
    p.add_argument("--method", choices=METHODS, default="exact",
                   help="simulation method (default exact)")
    p.add_argument("--mutation", choices=sorted(MUTATIONS), default=PAPER_SETTINGS.mutation,
                   help="gamultiobj mutation operator (default adaptfeasible)")
    p.add_argument("--mutation-rate", type=float, default=PAPER_SETTINGS.mutation_rate,
                   metavar="P", help="per-gene rate of --mutation uniform (default 0.05)")
    p.add_argument("--objective", choices=sorted(OBJECTIVES), default="evaluate",
                   help="'evaluate' is the paper's problem; others are cheap test problems")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def _run_sweep(args: argparse.Namespace) -> int:
    from fosp_utils.moga import GASettings
    from fosp_utils.sweep import make_jobs, run_sweep

    settings = GASettings(engine=args.engine, pop_size=args.pop, generations=args.gens,
                          mutation=args.mutation, mutation_rate=args.mutation_rate)
    jobs = make_jobs(args.chi, args.seeds, first_seed=args.first_seed, settings=settings,
                     method=args.method, objective=args.objective)
    if args.retries < 0:
        raise ValueError(f"--retries must be >= 0, got {args.retries}")
    workers = args.workers if args.workers is not None else os.cpu_count() or 1
    if args.scheduler is None:
        report = run_sweep(jobs, args.out, workers=workers,
                           progress=not args.no_progress, in_process=False,
                           retries=args.retries)
    else:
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
                report = run_sweep(jobs, args.out, executor=ex, progress=not args.no_progress,
                                   retries=args.retries)
        except ClusterError as e:
            print(f"python -m fosp_utils sweep: error: {e}", file=sys.stderr)
            return 2
    rate = report.n_evaluations / report.seconds if report.seconds > 0 else 0.0
    failed = report.count("failed")
    print(
        f"{len(jobs)} jobs: {report.count('computed')} computed, {report.count('cached')} cached, "
        f"{report.count('stale')} stale, {report.count('rejected')} rejected, {failed} failed; "
        f"{report.n_evaluations} evaluations in {report.seconds:.1f} s ({rate:.0f}/s); "
        f"results in {jobs[0].path(args.out).parent}",
        file=sys.stderr,
    )
    if failed:
        rest = "; the others have their files" if failed < len(jobs) else ""
        print(f"{report.failure_summary()}\n{failed} of {len(jobs)} jobs failed{rest}. "
              f"Rerun the same command to retry only the failed ones "
              f"(tracebacks in {Path(args.out) / 'sweep.log'}).", file=sys.stderr)
        return 1
    return 0


#: Sub-commands: name -> (add its arguments, run it and return the exit status).
COMMANDS: dict[str, tuple[Callable[[argparse.ArgumentParser], None],
                          Callable[[argparse.Namespace], int]]] = {
    "sweep": (_add_sweep, _run_sweep),
    "identify": (cli_identify.add_arguments, cli_identify.run),
    "export": (cli_export.add_arguments, cli_export.run),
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
                "identify": cli_identify.HELP, "export": cli_export.HELP}


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status (2 for a bad configuration)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return COMMANDS[args.command][1](args)
    except ValueError as e:
        parser.exit(2, f"{parser.prog} {args.command}: error: {e}\n")


if __name__ == "__main__":
    sys.exit(main())
