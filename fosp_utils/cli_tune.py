"""``python -m fosp_utils tune CONFIG.toml --out DIR [--workers N] [--scheduler ADDRESS]``.

Reads a TOML configuration (:mod:`fosp_utils.tune` documents its keys), runs
or resumes the MO-GA sweep on its plant and scenario into ``DIR``, chooses a
design and writes ``DIR/report.json``, ``DIR/report.md``, ``DIR/fronts.png``
and ``DIR/response.png``. Exit status: 0 on success, 1 when some job failed
every attempt (listed on stderr), 2 for a bad configuration, output folder
or choice (one line naming the key and its allowed range), 130/143 after
SIGINT/SIGTERM (finished jobs keep their files; rerun to resume).
"""

from __future__ import annotations

import argparse
import os
import signal
import sys

__all__ = ["add_arguments", "run", "HELP"]

HELP = "tune the structure for a plant from a TOML config: sweep, choose, report"
PROG = "python -m fosp_utils tune"


def add_arguments(p: argparse.ArgumentParser) -> None:
    from fosp_utils.experiment import OBJECTIVES

    p.formatter_class = argparse.RawDescriptionHelpFormatter
    p.epilog = "objectives ([search] objective):\n" + "\n".join(
        f"  {e.name}{' (' + ', '.join(e.aliases) + ')' if e.aliases else ''}: {e.summary}"
        for e in OBJECTIVES.values())
    p.add_argument("config", metavar="CONFIG.toml", help="the configuration (TOML)")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="output folder: result files, report.json, report.md, figures")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="worker processes of the local pool or of --scheduler local-cluster "
                        "(default: all cores, at most 1024)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run the jobs on a dask.distributed cluster (tcp://HOST:8786, "
                        "tls://HOST:8786 or 'local-cluster')")
    p.add_argument("--retries", type=int, default=2, metavar="N",
                   help="resubmissions of a job that failed (default 2, at most 100)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def _err(msg: str) -> int:
    print(f"{PROG}: error: {msg}", file=sys.stderr)
    return 2


def _run(args: argparse.Namespace) -> int:
    from fosp_utils.__main__ import _check_out, _raise_stop
    from fosp_utils.sweep import SweepInterrupted
    from fosp_utils.tune import load_config, tune

    cfg = load_config(args.config)
    if args.workers is not None and not 1 <= args.workers <= 1024:
        raise ValueError(f"--workers must be in [1, 1024], got {args.workers}")
    if not 0 <= args.retries <= 100:
        raise ValueError(f"--retries must be in [0, 100], got {args.retries}")
    out = _check_out(args.out)
    workers = args.workers if args.workers is not None else os.cpu_count() or 1
    previous = {s: signal.signal(s, _raise_stop) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        if args.scheduler is None:
            res = tune(cfg, out, workers=workers, progress=not args.no_progress,
                       in_process=False, retries=args.retries)
        else:
            try:
                from fosp_utils.cluster import LOCAL_CLUSTER, ClusterError, connect
            except ImportError as e:
                return _err(f"--scheduler needs the dask and distributed packages ({e})")
            if args.workers is not None and args.scheduler != LOCAL_CLUSTER:
                raise ValueError("--workers applies to the local pool and to --scheduler "
                                 "local-cluster; a cluster's workers are those started on it")
            try:
                with connect(args.scheduler, workers=workers) as ex:
                    res = tune(cfg, out, executor=ex, progress=not args.no_progress,
                               retries=args.retries)
            except ClusterError as e:
                return _err(str(e))
    except SweepInterrupted as e:
        print(f"{PROG}: interrupted by {signal.Signals(e.signum).name}; finished jobs are "
              f"saved in {out}; rerun the same command to resume", file=sys.stderr)
        return 128 + e.signum
    except RuntimeError as e:
        print(f"{e}\n{PROG}: some jobs failed every attempt; rerun to retry them "
              f"(tracebacks in {out / 'sweep.log'})", file=sys.stderr)
        return 1
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
    c, rep = res.choice, res.sweep
    print(f"{len(rep.outcomes)} jobs ({rep.count('cached')} cached), "
          f"{rep.n_evaluations} evaluations; chosen ({cfg.rule}): kp={c.kp:.6g} ki={c.ki:.6g} "
          f"lam={c.lam:.6g} chi={c.chi:g}, ITAE {c.itae:.6g}, energy {c.energy:.6g}; "
          f"report in {out / 'report.json'}", file=sys.stderr)
    return 0


def run(args: argparse.Namespace) -> int:
    """Run the command; returns the exit status."""
    try:
        return _run(args)
    except ValueError as e:
        return _err(str(e))
