"""Benchmark: wall time of the book's sweeps, run afresh into a temporary folder.

Run on a quiet machine, e.g. ``.venv/bin/python benchmarks/bench_sweeps.py paper``:

* ``paper``: the paper's experiment, as ``make sweep`` (9 chi, one seed);
* ``seeds21``: the 21-seed study, as ``make sweep-seeds``;
* ``book``: a fresh clone of this repository's HEAD built with ``make book``
  (environment, sweeps and every notebook), in a temporary folder.

The sweeps write into a temporary folder, never into ``results/``, so that
nothing is resumed from stored files. Extra arguments after ``--`` go to the
sweep CLI (``-- --workers 2``). Prints one line per run: what, seconds, load,
and the time of a fixed pure-Python loop just before it: on a shared virtual
machine the same work can take twice as long from one minute to the next,
and this calibration shows which runs met a fast or a slow phase.
``--repeat N`` runs N times and ends with the minimum, median and maximum.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SWEEPS = {"paper": [], "seeds21": ["--seeds", "21"]}


def run(cmd: list[str], cwd: Path) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, cwd=cwd, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def calibration() -> float:
    """Seconds of a fixed pure-Python loop (10 million additions): about 0.9 s here when fast."""
    t0 = time.perf_counter()
    total = 0
    for i in range(10_000_000):
        total += i
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("what", choices=[*SWEEPS, "book"])
    ap.add_argument("--repeat", type=int, default=1, help="runs (default 1)")
    args, extra = ap.parse_known_args()  # the rest, after "--", goes to the sweep
    if args.repeat < 1:
        ap.error(f"--repeat must be >= 1, got {args.repeat}")
    extra = [a for a in extra if a != "--"]
    times = []
    for _ in range(args.repeat):
        load, loop = os.getloadavg()[0], calibration()
        with tempfile.TemporaryDirectory(prefix="fosp-bench-") as tmp:
            if args.what == "book":
                clone = Path(tmp) / "clone"
                subprocess.run(["git", "clone", "--quiet", str(ROOT), str(clone)], check=True)
                seconds = run(["make", "book"], clone)
            else:
                cmd = [sys.executable, "-m", "fosp_utils", "sweep", "--out",
                       str(Path(tmp) / "out"), "--no-progress", *SWEEPS[args.what], *extra]
                seconds = run(cmd, ROOT)
        times.append(seconds)
        print(f"{args.what}: {seconds:.1f} s (load average at start {load:.2f}, "
              f"{os.cpu_count()} cores; calibration loop {loop:.2f} s)", flush=True)
    if len(times) > 1:
        times.sort()
        print(f"{args.what}, {len(times)} runs: min {times[0]:.1f} s, "
              f"median {times[len(times) // 2]:.1f} s, max {times[-1]:.1f} s")


if __name__ == "__main__":
    main()
