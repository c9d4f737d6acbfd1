"""Benchmark: cost of one design evaluation, exact versus approximated routes.

Run with ``make bench`` (or ``.venv/bin/python benchmarks/bench_evaluate.py``).

0. The stability test alone: ``check_stability`` per design and
   ``check_stability_batch`` in populations of 30, and their agreement.
1. ``evaluate(..., method="exact")`` over a few hundred designs drawn uniformly
   (seeded) from the GA's search box and the paper's nine chi values:
   median and 90th percentile of the wall time per call.
2. ``evaluate_batch`` on the same designs in populations of 30 (the GA's
   population; one chi per population, as in a sweep job): median and 90th
   percentile of the time per design, the peak memory of one population
   (tracemalloc, in a separate pass), the worst self-check, and a check that
   every result equals ``evaluate``'s.
3. The paper-faithful rational route (``method="approx"``) on a subset.
4. The direct port of the paper's set-up (Oustaloup N=5 on [1e-3, 1e3] rad/s,
   python-control ``forced_response`` at the Simulink step of 0.0005 s) on a
   few designs: its time, and the speed ratios to ``evaluate`` and to
   ``evaluate_batch`` measured in this same run.

``--profile`` adds a cProfile of ``evaluate_batch``: where the time goes per
design. Timing is wall time on whatever else the machine is doing; ratios
measured in one run are meaningful under load, absolute times only on a quiet
machine. Nothing here is asserted: it prints figures for the README.
"""

from __future__ import annotations

import argparse
import cProfile
import os
import platform
import pstats
import time
import tracemalloc

import numpy as np

from fosp_utils import Design, Plant, evaluate, evaluate_batch
from fosp_utils import exact as exact_engine
from fosp_utils.approx_sim import direct_port_simulate
from fosp_utils.metrics import itae
from fosp_utils.moga import PAPER_SPACE
from fosp_utils.scenario import PAPER_SCENARIO
from fosp_utils.stability import check_stability

try:  # absent before the batched stability test: the bench still runs there
    from fosp_utils.stability import check_stability_batch
except ImportError:  # pragma: no cover
    check_stability_batch = None

CHI = np.round(np.arange(0.2, 1.81, 0.2), 1)
POP = 30
PLANT = Plant()


def sample_designs(n: int, seed: int) -> list[tuple[float, float, float, float]]:
    """``n`` designs from the GA box; chi constant within each population of 30."""
    rng = np.random.default_rng(seed)
    lo, hi = PAPER_SPACE.lo, PAPER_SPACE.hi
    X = lo + (hi - lo) * rng.random((n, 3))
    chi = np.repeat(rng.choice(CHI, -(-n // POP)), POP)[:n]
    return [(float(a), float(b), float(c), float(d)) for (a, b, c), d in zip(X, chi, strict=True)]


class Time(float):
    """Wall time in seconds, with the process CPU time as ``.cpu``.

    On a shared machine the CPU time is the steadier figure: wall time also
    counts the time the scheduler gives to other processes.
    """

    def __new__(cls, wall: float, cpu: float) -> Time:
        t = super().__new__(cls, wall)
        t.cpu = cpu
        return t

    def per(self, n: int) -> Time:
        return Time(self / n, self.cpu / n)


def timed(fn, *args, **kwargs):
    t0, c0 = time.perf_counter(), time.process_time()
    out = fn(*args, **kwargs)
    return out, Time(time.perf_counter() - t0, time.process_time() - c0)


def summary(ts: list[Time]) -> str:
    a = np.asarray(ts) * 1e3
    c = np.asarray([t.cpu for t in ts]) * 1e3
    return (f"median {np.median(a):7.3f} ms   p90 {np.percentile(a, 90):7.3f} ms   "
            f"[CPU: median {np.median(c):7.3f} ms   p90 {np.percentile(c, 90):7.3f} ms]   "
            f"(load average {os.getloadavg()[0]:.2f})")


def bench_stability(designs):
    """The stability test alone: one design per call, and populations of 30."""
    ds = [Design(*d) for d in designs]
    ts = [timed(check_stability, d, PLANT)[1] for d in ds]
    per_design, same = [], True
    for i in range(0, len(ds), POP):
        rs, dt = timed(check_stability_batch, ds[i : i + POP], PLANT)
        per_design.append(dt.per(len(rs)))
        same &= all(repr(a) == repr(check_stability(d, PLANT))
                    for a, d in zip(rs, ds[i : i + POP], strict=True))
    print(f"\n[0] stability test alone, {len(ds)} designs:")
    print("    check_stability, per design        " + summary(ts))
    print("    check_stability_batch of 30, per design " + summary(per_design))
    print(f"    every result identical to check_stability's: {same}")


def bench_single(designs):
    ts, worst, evs = [], 0.0, []
    for d in designs:
        ev, dt = timed(evaluate, *d)
        ts.append(dt)
        evs.append(ev)
        if ev.stable:
            worst = max(worst, ev.error.worst())
    n_unstable = sum(not e.stable for e in evs)
    print(f"\n[1] evaluate(method='exact'), {len(designs)} designs from the GA box "
          f"({n_unstable} unstable):")
    print("    per design " + summary(ts))
    print(f"    worst self-check over stable designs: {worst:.1e}")
    return ts, evs


def bench_batch(designs, reference):
    pops = [designs[i : i + POP] for i in range(0, len(designs), POP)]
    per_design, out = [], []
    for p in pops:
        evs, dt = timed(evaluate_batch, p)
        per_design.append(dt.per(len(p)))
        out += evs
    worst = max((e.error.worst() for e in out if e.stable), default=0.0)
    same = all(a.itae == b.itae and a.energy == b.energy and a.stable == b.stable
               for a, b in zip(out, reference, strict=True))
    # The engine keeps a per-thread workspace between calls; drop it, so that
    # the first traced population allocates it and the peak includes it.
    exact_engine._local.workspace = None
    tracemalloc.start()
    peaks = []
    for p in pops:
        tracemalloc.reset_peak()
        base = tracemalloc.get_traced_memory()[0]
        evaluate_batch(p)
        peaks.append(tracemalloc.get_traced_memory()[1] - base)
    tracemalloc.stop()
    print(f"\n[2] evaluate_batch, {len(pops)} populations of {POP}:")
    print("    per design " + summary(per_design))
    ws = exact_engine._local.workspace
    print(f"    peak memory per population: {max(peaks) / 2**20:.1f} MiB (tracemalloc), "
          f"including the workspace the engine keeps between calls "
          f"({(ws.nbytes if ws is not None else 0) / 2**20:.1f} MiB)")
    print(f"    worst self-check over stable designs: {worst:.1e}")
    print(f"    every ITAE, energy and stable equal to evaluate's: {same}")
    return per_design


def bench_approx(designs):
    ts_a, errs = [], []
    for d in designs:
        ev_a, dt = timed(evaluate, *d, method="approx")
        ts_a.append(dt)
        ev = evaluate(*d)
        if ev.stable and ev_a.stable:
            errs.append((abs(ev_a.itae / ev.itae - 1), abs(ev_a.energy / ev.energy - 1)))
    e = np.array(errs)
    print(f"\n[3] evaluate(method='approx'), {len(ts_a)} designs:")
    print("    per design " + summary(ts_a))
    if e.size:
        print(f"    worst relative error vs exact: ITAE {e[:, 0].max():.1e}, "
              f"energy {e[:, 1].max():.1e}")


def bench_port(designs, n, t_single, t_batch):
    print(f"\n[4] direct port (Oustaloup N=5, forced_response at 0.0005 s), {n} designs:")
    port_designs = [(1.5, 0.08, 1.2, 0.8), (5.0, 0.3, 1.8, 0.2), (0.8, 0.04, 0.3, 1.8)]
    port_designs += designs[: max(0, n - len(port_designs))]
    t_port = []
    for d in port_designs[:n]:
        ev = evaluate(*d)
        res, dt = timed(direct_port_simulate, *d)
        t_port.append(dt)
        j1 = itae(res.t, res.y, PAPER_SCENARIO)
        print(f"    {d}: port {dt:6.1f} s; port error ITAE {j1 / ev.itae - 1:+.2%}, "
              f"energy {res.energy / ev.energy - 1:+.2%}")
    if t_port:
        tp = float(np.median(t_port))
        cp = float(np.median([t.cpu for t in t_port]))
        cs = float(np.median([t.cpu for t in t_single]))
        cb = float(np.median([t.cpu for t in t_batch]))
        print(f"    median port time / median evaluate time: {tp / np.median(t_single):,.0f}x "
              f"(CPU time: {cp / cs:,.0f}x)")
        print(f"    median port time / median evaluate_batch time per design: "
              f"{tp / np.median(t_batch):,.0f}x (CPU time: {cp / cb:,.0f}x)")


def profile_batch(designs):
    pops = [designs[i : i + POP] for i in range(0, len(designs), POP)]
    pr = cProfile.Profile()
    pr.enable()
    for p in pops:
        evaluate_batch(p)
    pr.disable()
    st = pstats.Stats(pr)
    total = st.total_tt
    print(f"\n[profile] evaluate_batch, cProfile, {len(designs)} designs: "
          f"{total / len(designs) * 1e3:.2f} ms per design under the profiler "
          f"(load average {os.getloadavg()[0]:.2f})")
    rows = sorted(st.stats.items(), key=lambda kv: -kv[1][3])  # cumulative
    for (file, _line, name), (_, _, _, ct, _) in rows[:40]:
        if "fosp_utils" in file or name.startswith("<built-in"):
            print(f"    {ct / len(designs) * 1e3:7.3f} ms  {os.path.basename(file)}:{name}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--designs", type=int, default=300)
    ap.add_argument("--approx", type=int, default=20)
    ap.add_argument("--port", type=int, default=3, help="designs for the direct port (~8 s each)")
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--profile", action="store_true", help="cProfile evaluate_batch")
    args = ap.parse_args()

    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, "
          f"{platform.python_implementation()} {platform.python_version()}, "
          f"load average {os.getloadavg()[0]:.2f}")
    designs = sample_designs(args.designs, args.seed)
    evaluate(*designs[0])  # warm caches (FFT plans, quadrature rules)
    evaluate_batch(designs[:2])
    if check_stability_batch is not None:
        bench_stability(designs)
    t_single, ref = bench_single(designs)
    t_batch = bench_batch(designs, ref)
    if args.approx:
        bench_approx(designs[: args.approx])
    bench_port(designs, args.port, t_single, t_batch)
    if args.profile:
        profile_batch(designs)


if __name__ == "__main__":
    main()
