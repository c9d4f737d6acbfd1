"""The exact simulator: step responses of the irrational loop by two inversions.

The loop is linear, so the output and control signal of a scenario are sums of
shifted step responses of the closed-loop maps ``Y/R``, ``U/R``, ``Y/D`` and
``U/D`` (:mod:`fosp_utils.models`), and each step response is the inverse
Laplace transform of ``H(s)/s``:

* for ``t >= t_short`` (2 s by default) by the tail-corrected damped Fourier
  series on the output grid (:class:`fosp_utils.invlap.FourierSeries`);
* for ``t < t_short`` by the fixed Talbot contour
  (:class:`fosp_utils.invlap.Talbot`), which also resolves the layer in which
  ``u`` collapses from ``kp**lam`` after the set-point step, however thin.

ITAE, energy and deviation energy are integrated by Simpson's rule on the
grid, except on the first ``t_short`` seconds after each step, where a graded
Gauss-Legendre rule (logarithmic panels down to ``1e-16 t_short``, then linear
panels) is evaluated with Talbot values.

The engine works on a batch of designs at once. Everything that does not
depend on the design is computed once and cached: per scenario and settings
the grid, the abscissae of both inversions and the quadrature rule
(:func:`_grid`); per plant, model and chi the plant and predictor blocks on
those abscissae (:func:`_blocks`). A GA job keeps chi, plant and model fixed,
so what remains per design is one real logarithm, one ``atan2`` and one
complex exponential per abscissa (the controller,
:func:`fosp_utils.models.fopi_power_inplace`), the loop algebra, one inverse real FFT per map and
the short-time Talbot sums. ``U/D = -Y/R`` is not inverted but negated
(:data:`_DERIVED`), and the scratch arrays are reused from chunk to chunk
(:class:`_Workspace`): fresh ones cost a page fault per page.

Self-check
----------
The two inversions are compared on a few grid points just above ``t_short``.
Their largest disagreement ``e_y`` (``e_u``), scaled by the step amplitudes,
bounds the inversion error of ``y`` (``u``): the Fourier series is least
accurate there (its tail correction improves with ``t``) and so is the Talbot
contour (it degrades with ``t``). That bound is folded into the error estimates
of the integrals: ``e_y (t_end**2 - t_r**2) / 2`` for ITAE and
``e_u (2 integral |u| dt + e_u (t_end - t_r))`` for energy, added to the
Simpson step-halving estimate, each relative to its integral. When the worst
estimate exceeds :data:`ACCURACY_THRESHOLD`, :func:`warn_if_inaccurate` issues
an :class:`AccuracyWarning`.

The Fourier tail correction takes its differences from samples spread over a
fixed band above the Nyquist frequency, whatever the FFT length (long horizons
would otherwise lose it to rounding), and it needs ``t_short`` to span at least
:data:`MIN_SHORT_STEPS` grid intervals. On a coarser output grid the engine
computes on a grid refined by an integer factor and returns every ``k``-th
sample; it refuses (``ValueError``) when the refined horizon would need an FFT
longer than :data:`MAX_FFT`.
"""

from __future__ import annotations

import math
import threading
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from fosp_utils.invlap import FourierSeries, Talbot
from fosp_utils.metrics import StepMetrics, step_metrics_batch, trapezoid
from fosp_utils.models import Design, Plant, fopi_power_inplace, predictor_responses
from fosp_utils.scenario import Scenario

__all__ = [
    "ExactSettings",
    "ErrorEstimate",
    "ExactResult",
    "AccuracyWarning",
    "ACCURACY_THRESHOLD",
    "MIN_SHORT_STEPS",
    "MAX_FFT",
    "exact_batch",
    "warn_if_inaccurate",
]

#: ``ErrorEstimate.worst()`` above this warns (:class:`AccuracyWarning`). The
#: GA box of the paper stays below 1e-5 at the default settings.
ACCURACY_THRESHOLD: float = 1e-4
#: Grid intervals that ``t_short`` must span for the Fourier tail correction.
MIN_SHORT_STEPS: int = 16
#: Longest FFT (points) the engine uses; longer horizons are refused.
MAX_FFT: int = 1 << 21


class AccuracyWarning(RuntimeWarning):
    """The exact simulator's self-check exceeds :data:`ACCURACY_THRESHOLD`."""


@dataclass(frozen=True)
class ExactSettings:
    """Numerical settings of the exact simulator.

    Parameters
    ----------
    t_short : float
        Seconds after each step handled by the Talbot contour and the graded
        quadrature; the Fourier series takes over beyond. Must be a multiple
        of the scenario's ``dt``.
    talbot_nodes : int
        Nodes of the Talbot contour (even).
    tail_terms : int
        Summation-by-parts terms of the Fourier tail correction.
    aliasing : float
        Target aliasing error of the Fourier series, relative to the final
        value of a step response.
    check_points : int
        Grid points above ``t_short`` at which both inversions are compared.
    layer_decades : int
        Logarithmic quadrature panels (one per decade) below
        ``t_short / 20``.
    gauss_nodes : int
        Gauss-Legendre nodes per panel.
    linear_panels : int
        Linear panels on ``[t_short / 20, t_short]``.
    """

    t_short: float = 2.0
    talbot_nodes: int = 32
    tail_terms: int = 8
    aliasing: float = 1e-12
    check_points: int = 8
    layer_decades: int = 16
    gauss_nodes: int = 6
    linear_panels: int = 6

    def __post_init__(self) -> None:
        if not (self.t_short > 0 and np.isfinite(self.t_short)):
            raise ValueError(f"t_short must be finite and > 0, got {self.t_short!r}")
        for name in ("check_points", "layer_decades", "gauss_nodes", "linear_panels"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {getattr(self, name)!r}")
        Talbot(self.talbot_nodes)  # validates


class ErrorEstimate(NamedTuple):
    """Self-check of the exact simulator.

    ``y`` and ``u`` are the largest absolute disagreements between the Talbot
    and Fourier inversions on their overlap (scaled by the step amplitudes).
    ``itae`` and ``energy`` are relative error estimates of each integral:
    the Simpson step-halving estimate plus the inversion disagreement
    integrated over the horizon (module docstring). All are NaN for other
    methods.
    """

    y: float
    u: float
    itae: float
    energy: float

    def worst(self) -> float:
        """Largest of the four estimates (NaN if any is NaN)."""
        return max(self)


_NO_ESTIMATE = ErrorEstimate(np.nan, np.nan, np.nan, np.nan)


class ExactResult(NamedTuple):
    """One design's exact responses on the output grid and its integrals.

    ``y`` and ``u`` are None, and ``metrics`` holds the step metrics of ``y``,
    when :func:`exact_batch` ran with ``signals=False``.
    """

    y: NDArray[np.float64] | None
    u: NDArray[np.float64] | None
    itae: float
    energy: float
    error: ErrorEstimate
    deviation_energy: float
    metrics: StepMetrics | None = None


def warn_if_inaccurate(error: ErrorEstimate, where: str = "") -> None:
    """Warn (:class:`AccuracyWarning`) if ``error.worst()`` exceeds the threshold."""
    worst = error.worst()
    if worst > ACCURACY_THRESHOLD:
        warnings.warn(
            f"exact simulator self-check {worst:.2g} exceeds {ACCURACY_THRESHOLD:g}{where} "
            f"(y {error.y:.2g}, u {error.u:.2g}, ITAE {error.itae:.2g}, "
            f"energy {error.energy:.2g}); the objectives may be inaccurate: shorten the "
            "horizon, refine dt or revise ExactSettings",
            AccuracyWarning,
            stacklevel=3,
        )


# --------------------------------------------------------------------------- grid


class _Event(NamedTuple):
    time: float
    index: int
    amplitude: float
    y_map: str
    u_map: str


@lru_cache(maxsize=16)
def _window_rule(t_short: float, settings: ExactSettings) -> tuple[NDArray, NDArray]:
    """Nodes and weights on ``(0, t_short]``: log panels, then linear panels."""
    x, w = np.polynomial.legendre.leggauss(settings.gauss_nodes)
    tau_c = t_short / 20.0
    nodes, weights = [], []
    edges = np.log(tau_c) + np.log(10.0) * np.arange(-settings.layer_decades, 1)
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        xm = 0.5 * (hi + lo) + 0.5 * (hi - lo) * x
        tau = np.exp(xm)
        nodes.append(tau)
        weights.append(0.5 * (hi - lo) * w * tau)  # d tau = tau d(log tau)
    # Panels no wider than at the default t_short = 2 s: a long window holds
    # the kink of |r - y| at the overshoot, which one wide Gauss panel misses
    # (t_short = 495 s with 6 panels moved ITAE by 7e-5).
    panels = max(settings.linear_panels, math.ceil(settings.linear_panels * t_short / 2.0))
    lin = np.linspace(tau_c, t_short, panels + 1)
    for lo, hi in zip(lin[:-1], lin[1:], strict=True):
        nodes.append(0.5 * (hi + lo) + 0.5 * (hi - lo) * x)
        weights.append(0.5 * (hi - lo) * w)
    return np.concatenate(nodes), np.concatenate(weights)


def _events(scenario: Scenario, dt: float) -> list[_Event]:
    ev = []
    if scenario.r != 0.0:
        ev.append(_Event(scenario.t_r, round(scenario.t_r / dt), scenario.r, "yr", "ur"))
    if scenario.d != 0.0:
        ev.append(_Event(scenario.t_d, round(scenario.t_d / dt), scenario.d, "yd", "ud"))
    return ev


def _refinement(scenario: Scenario, settings: ExactSettings) -> tuple[int, int]:
    """Return ``(js, k)``: ``t_short`` in internal steps, and the grid refinement factor."""
    dt = scenario.dt
    js = settings.t_short / dt
    if abs(js - round(js)) > 1e-9 * max(js, 1.0):
        raise ValueError(
            f"t_short = {settings.t_short} must be an integer multiple of dt = {dt}"
        )
    js = round(js)
    k = max(1, math.ceil(MIN_SHORT_STEPS / js))
    n_fine = scenario.n_steps * k
    if 2 * n_fine > MAX_FFT:
        raise ValueError(
            f"t_end / dt = {scenario.n_steps} grid steps"
            + (f", refined {k}x so that t_short spans {MIN_SHORT_STEPS} steps," if k > 1 else "")
            + f" exceeds what the exact method can hold accurately (at most {MAX_FFT // 2} "
            "internal steps); shorten t_end or coarsen dt"
        )
    return js * k, k


def _check_spacing(events: list[_Event], t_end: float, t_short: float) -> None:
    times = [e.time for e in events] + [t_end]
    for a, b in zip(times[:-1], times[1:], strict=True):
        if b - a < t_short:
            raise ValueError(
                f"events at {a} s and {b} s are closer than t_short = {t_short} s; "
                "the exact method needs them at least t_short apart"
            )


#: Maps obtained from another without an inversion: ``U/D = -G U/R = -Y/R``.
#: Negation is exact and every step of the inversion is odd in its input
#: (products, sums, the FFT, the tail's differences and the Talbot sums), so
#: ``-step(Y/R)`` equals the inverted ``U/D`` bit for bit (up to the sign of an
#: exact zero), at a quarter less inversion work.
_DERIVED = {"ud": "yr"}


def _map_order(maps: set[str]) -> tuple[list[str], int]:
    """The maps to invert (sorted), then those derived from them by negation; how many to invert."""
    derived = sorted(m for m in maps if _DERIVED.get(m) in maps)
    inverted = sorted(maps - set(derived))
    return inverted + derived, len(inverted)


@dataclass(frozen=True, eq=False)
class _Grid:
    """Everything of one scenario and settings that does not depend on the design."""

    dt: float  # internal spacing
    k: int  # output grid = internal grid [::k]
    js: int
    n_grid: int
    n_tau: int
    events: list
    maps: list  # inverted maps first (n_inverted of them), then the derived ones
    n_inverted: int
    fourier: FourierSeries
    talbot: Talbot
    s: NDArray  # all abscissae: Fourier, then Talbot (time-major)
    inv_s: NDArray
    nf: int
    talbot_shape: tuple
    n_tg: int  # Talbot times on the grid; the quadrature nodes follow
    tau_q: NDArray
    w_q: NDArray
    tau_t: NDArray
    t: NDArray  # internal time grid
    ref: NDArray  # r(t) on it
    window: list  # per event: (times, r(times), [(other, x) for earlier events])
    segments: list  # Simpson segments (lo, hi) in internal indices
    check_points: int


@lru_cache(maxsize=4)
def _grid(scenario: Scenario, settings: ExactSettings) -> _Grid:
    js, k = _refinement(scenario, settings)
    dt = scenario.dt / k
    events = _events(scenario, dt)
    _check_spacing(events, scenario.t_end, settings.t_short)
    n_grid = scenario.n_steps * k + 1
    n_tau = n_grid - min((e.index for e in events), default=0)
    L = 1 << int(np.ceil(np.log2(2 * max(n_tau, js + settings.check_points + 4))))
    # The tail's differences come from samples `stride` apart; at a fixed
    # stride their span in omega shrinks like 1/L and rounding takes over
    # (at L = 2**21 the series is wrong by O(10) at t = 2 s). Keep the span.
    fourier = FourierSeries(dt, L, aliasing=settings.aliasing, tail_terms=settings.tail_terms,
                            tail_stride=max(32, L // 512))
    talbot = Talbot(settings.talbot_nodes)
    tau_grid = dt * np.arange(1, js + settings.check_points)
    tau_q, w_q = _window_rule(settings.t_short, settings)
    tau_t = np.concatenate([tau_grid, tau_q])
    s_f = fourier.nodes()
    s_t = talbot.nodes(tau_t)
    s = np.concatenate([s_f, s_t.ravel()])
    t = np.arange(n_grid) * dt
    window = []
    for e in events:
        tw = e.time + tau_q
        earlier = [(o, (tw - o.time) / dt) for o in events if o.time < e.time]
        window.append((tw, scenario.reference(tw), earlier))
    maps, n_inverted = _map_order({m for e in events for m in (e.y_map, e.u_map)})
    bounds = [e.index + js for e in events]
    ends = [e.index for e in events[1:]] + [n_grid - 1]
    for arr in (s, tau_q, w_q, t):
        arr.setflags(write=False)
    return _Grid(
        dt=dt, k=k, js=js, n_grid=n_grid, n_tau=n_tau, events=events,
        maps=maps, n_inverted=n_inverted,
        fourier=fourier, talbot=talbot, s=s, inv_s=1.0 / s, nf=s_f.size,
        talbot_shape=s_t.shape, n_tg=tau_grid.size, tau_q=tau_q, w_q=w_q, tau_t=tau_t,
        t=t, ref=scenario.reference(t), window=window,
        segments=list(zip(bounds, ends, strict=True)), check_points=settings.check_points,
    )


class _Blocks(NamedTuple):
    """Plant and predictor on the grid's abscissae, for one ``(plant, model, chi)``."""

    gp1: NDArray
    g: NDArray
    neg_g: NDArray
    g3: NDArray
    h: NDArray  # g + g3, the loop's H (unused with a perfect model)
    perfect: bool


#: Grids with more abscissae than this keep no blocks in the cache (a long
#: horizon's blocks take tens of MB each).
_CACHE_ABSCISSAE = 1 << 16


def _blocks(grid: _Grid, plant: Plant, model: Plant, chi: float) -> _Blocks:
    """The blocks of ``(plant, model, chi)`` on ``grid``, cached for small grids."""
    if grid.s.size > _CACHE_ABSCISSAE:
        return _compute_blocks(grid, plant, model, chi)
    return _cached_blocks(grid, plant, model, chi)


def _compute_blocks(grid: _Grid, plant: Plant, model: Plant, chi: float) -> _Blocks:
    # The predictor of models.loop_responses itself, so that the batched engine
    # reproduces the one-design results bit for bit.
    s = grid.s
    gp1, gp2, one_minus_gp2 = predictor_responses(s, chi, model)
    g3 = gp1 * one_minus_gp2
    perfect = model == plant
    g = gp1 * gp2 if perfect else plant.K * np.exp(-plant.n * np.log1p(plant.T * s))
    return _Blocks(gp1, g, -g, g3, g + g3, perfect)


_cached_blocks = lru_cache(maxsize=32)(_compute_blocks)


# --------------------------------------------------------------------------- steps


class _Workspace:
    """Scratch arrays reused from chunk to chunk and, for small grids, call to call.

    A fresh large array costs a page fault per 4 KiB page (the kernel zeroes
    each new page): at the paper's scenario that was a quarter of the engine's
    CPU time. Each name keeps one flat buffer, grown on demand; a request
    returns a C-contiguous view of the shape asked for, the memory layout of a
    fresh array, so every ufunc runs the same loop and gives the same bits.
    """

    def __init__(self) -> None:
        self._bufs: dict[str, NDArray] = {}

    def get(self, name: str, shape: tuple[int, ...], dtype: type = np.float64) -> NDArray:
        """An uninitialised C-contiguous array ``shape`` in the buffer ``name``."""
        n = math.prod(shape)
        buf = self._bufs.get(name)
        if buf is None or buf.dtype != dtype or buf.size < n:
            buf = self._bufs[name] = np.empty(n, dtype)
        return buf[:n].reshape(shape)

    @property
    def nbytes(self) -> int:
        """Bytes held."""
        return sum(b.nbytes for b in self._bufs.values())


#: A thread keeps its workspace between calls while it holds at most this many
#: bytes (about 32 MB at the paper's scenario and the default chunk); larger
#: ones are freed at the end of each call. Thread-local: a dask worker may run
#: several jobs in one process.
_KEEP_BYTES = 64 << 20
_local = threading.local()


def _transforms(
    grid: _Grid, b: _Blocks, kp: NDArray, ki: NDArray, lam: NDArray, ws: _Workspace
) -> NDArray:
    """``H(s)/s`` of every inverted map, shape ``(designs, n_inverted, abscissae)``.

    The operations of ``models.loop_responses`` (in place, same operands and
    order), so the one-design and batched results agree bit for bit.
    """
    s = grid.s
    m, n = kp.size, s.size
    maps = grid.maps[: grid.n_inverted]
    gc = ws.get("gc", (m, n), np.complex128)
    np.multiply(ki[:, None], grid.inv_s, out=gc)
    np.add(gc, kp[:, None], out=gc)
    fopi_power_inplace(gc, lam[:, None], ws.get("r2", (m, n)), ws.get("sq", (m, n)))
    delta = ws.get("inv", (m, n), np.complex128)
    np.multiply(gc, b.gp1 if b.perfect else b.h, out=delta)
    np.add(delta, 1.0, out=delta)
    inv = np.divide(1.0, delta, out=delta)
    ur = gc if "yd" not in maps else ws.get("ur", (m, n), np.complex128)
    np.multiply(gc, inv, out=ur)
    F = ws.get("F", (m, len(maps), n), np.complex128)
    for i, name in enumerate(maps):
        out = F[:, i]
        if name == "ur":
            np.multiply(ur, grid.inv_s, out=out)
        elif name == "yr":
            np.multiply(np.multiply(b.g, ur, out=out), grid.inv_s, out=out)
        elif name == "ud":
            np.multiply(np.multiply(b.neg_g, ur, out=out), grid.inv_s, out=out)
        else:
            yd = np.multiply(gc, b.g3, out=out)
            yd += 1.0
            np.multiply(b.g, yd, out=yd)
            np.multiply(yd, inv, out=yd)
            np.multiply(yd, grid.inv_s, out=yd)
    return F


def _invert(
    grid: _Grid, F: NDArray, jump_ur: NDArray, ws: _Workspace
) -> tuple[NDArray, NDArray, NDArray]:
    """Step responses on the internal grid, at the quadrature nodes, and the disagreement.

    ``F`` holds the inverted maps; the derived ones are negated copies.
    Returns ``(steps, f_q, disagreement)`` of shapes ``(m, maps, n_tau)``,
    ``(m, maps, nodes)`` and ``(m, maps)``.
    """
    nf, js, cp, nc = grid.nf, grid.js, grid.check_points, grid.n_inverted
    m = F.shape[0]
    jump = np.zeros(F.shape[:2])
    if "ur" in grid.maps:
        jump[:, grid.maps.index("ur")] = jump_ur
    J = jump[:, :, None].copy()
    # H(inf) of each map: u jumps by kp^lam at the set-point step. The tail
    # correction's error scales with |F| at the band edge, so invert H - H(inf)
    # (and add the step back exactly) when that is smaller there: when the
    # collapse of u is resolved by the grid, not when it is far thinner.
    n_edge = grid.fourier.L // 2
    inv_s = grid.inv_s
    edge = np.abs(F[:, :, n_edge])
    J[np.abs(F[:, :, n_edge] - J[:, :, 0] * inv_s[n_edge]) >= edge] = 0.0
    Ff = F[:, :, :nf]
    # In place (F is ours, and its Fourier part is not read again); x - 0 = x,
    # so only the rows whose jump is taken out are touched.
    for i, c in zip(*np.nonzero(J[:, :, 0]), strict=True):
        Ff[i, c] -= J[i, c] * inv_s[:nf]
    full = ws.get("series", (m, len(grid.maps), grid.fourier.L))
    f_fourier = grid.fourier.combine(Ff, grid.n_tau, overwrite=True, out=full[:, :nc])
    f_fourier += J
    f_talbot = grid.talbot.combine(
        grid.tau_t, F[:, :, nf:].reshape(*F.shape[:2], *grid.talbot_shape)
    )
    f_tgrid, f_q = f_talbot[:, :, : grid.n_tg], f_talbot[:, :, grid.n_tg :]
    # value at 0+, Talbot below t_short, Fourier above
    dis = np.max(np.abs(f_tgrid[:, :, js - 1 :] - f_fourier[:, :, js : js + cp]), axis=-1)
    f_fourier[:, :, 0] = jump
    f_fourier[:, :, 1:js] = f_tgrid[:, :, : js - 1]
    steps = full[:, :, : grid.n_tau]
    if nc == len(grid.maps):
        return steps, f_q, dis
    src = [grid.maps.index(_DERIVED[name]) for name in grid.maps[nc:]]
    np.negative(steps[:, src], out=steps[:, nc:])
    return steps, np.concatenate([f_q, -f_q[:, src]], axis=1), np.concatenate(
        [dis, dis[:, src]], axis=1)


def _signals(grid: _Grid, steps: NDArray, ws: _Workspace) -> tuple[NDArray, NDArray]:
    """``y`` and ``u`` on the internal grid, shape ``(m, n_grid)``."""
    m = steps.shape[0]
    y = ws.get("y", (m, grid.n_grid))
    u = ws.get("u", (m, grid.n_grid))
    y.fill(0.0)
    u.fill(0.0)
    for e in grid.events:
        k = grid.n_grid - e.index
        tmp = ws.get("tmp", (m, k))
        y[:, e.index :] += np.multiply(steps[:, grid.maps.index(e.y_map), :k], e.amplitude,
                                       out=tmp)
        u[:, e.index :] += np.multiply(steps[:, grid.maps.index(e.u_map), :k], e.amplitude,
                                       out=tmp)
    return y, u


def _lagrange4(f: NDArray[np.float64], x: NDArray[np.float64]) -> NDArray[np.float64]:
    """Cubic Lagrange interpolation of grid samples ``f[..., k]`` at fractional indices ``x``."""
    i = np.clip(np.floor(x).astype(int) - 1, 0, f.shape[-1] - 4)
    p = x - i
    f0, f1, f2, f3 = f[..., i], f[..., i + 1], f[..., i + 2], f[..., i + 3]
    return (
        -f0 * (p - 1) * (p - 2) * (p - 3) / 6
        + f1 * p * (p - 2) * (p - 3) / 2
        - f2 * p * (p - 1) * (p - 3) / 2
        + f3 * p * (p - 1) * (p - 2) / 6
    )


def _simpson(f: NDArray[np.float64], dt: float) -> tuple[float, float]:
    """Composite Simpson integral of samples ``f`` and an estimate of its error.

    Simpson is the Richardson extrapolation of the trapezoid from ``2 dt`` to
    ``dt``; the estimate compares it with the same rule at ``2 dt``
    (``|S_dt - S_2dt| / 15``). An odd last interval is added by the trapezoid.
    """
    m = f.size - 1
    if m < 2:
        return trapezoid(f, dt), 0.0
    me = m - (m % 2)
    s_h = dt / 3.0 * (f[0] + f[me] + 4.0 * f[1:me:2].sum() + 2.0 * f[2:me - 1:2].sum())
    tail = trapezoid(f[me:], dt)
    if me < 4:
        return float(s_h + tail), 0.0
    m4 = me - (me % 4)
    g = f[: m4 + 1]
    s_a = dt / 3.0 * (g[0] + g[-1] + 4.0 * g[1:-1:2].sum() + 2.0 * g[2:-1:2].sum())
    g2 = g[::2]
    s_b = 2 * dt / 3.0 * (g2[0] + g2[-1] + 4.0 * g2[1:-1:2].sum() + 2.0 * g2[2:-1:2].sum())
    return float(s_h + tail), float(abs(s_a - s_b) / 15.0)


def _simpson_rows(f: NDArray[np.float64], dt: float) -> tuple[NDArray, NDArray]:
    """:func:`_simpson` of every row of ``f`` (any leading shape): the same operations on each row.

    Each row's sums run along that row alone, so every value equals
    :func:`_simpson` of the row bit for bit. When ``m4 == me`` the estimate's
    fine rule is the integral's own (the same sums of the same samples), so it
    is not summed twice.
    """
    m = f.shape[-1] - 1
    if m < 2:
        flat = f.reshape(-1, f.shape[-1])
        return (np.array([trapezoid(r, dt) for r in flat]).reshape(f.shape[:-1]),
                np.zeros(f.shape[:-1]))
    me = m - (m % 2)
    s_h = dt / 3.0 * (f[..., 0] + f[..., me] + 4.0 * f[..., 1:me:2].sum(axis=-1)
                      + 2.0 * f[..., 2:me - 1:2].sum(axis=-1))
    g = f[..., me:]
    # the trapezoid of the odd last interval (metrics.trapezoid, row by row)
    tail = dt * (g.sum(axis=-1) - 0.5 * (g[..., 0] + g[..., -1])) if g.shape[-1] >= 2 else 0.0
    if me < 4:
        return s_h + tail, np.zeros(f.shape[:-1])
    m4 = me - (me % 4)
    g = f[..., : m4 + 1]
    if m4 == me:
        s_a = s_h
    else:
        s_a = dt / 3.0 * (g[..., 0] + g[..., -1] + 4.0 * g[..., 1:-1:2].sum(axis=-1)
                          + 2.0 * g[..., 2:-1:2].sum(axis=-1))
    g2 = g[..., ::2]
    s_b = 2 * dt / 3.0 * (g2[..., 0] + g2[..., -1] + 4.0 * g2[..., 1:-1:2].sum(axis=-1)
                          + 2.0 * g2[..., 2:-1:2].sum(axis=-1))
    return s_h + tail, np.abs(s_a - s_b) / 15.0


def _steady_controls(grid: _Grid, K: float) -> list[float]:
    """Steady control after each event: ``r/K``, then ``r/K - d``.

    The plant input ``u + d`` settles where ``K (u + d) = r``. Each window and
    each Simpson segment lies within one phase, so one constant serves it
    (a step of ``u_ss`` inside a Simpson panel would cost O(dt)).
    """
    out, uss = [], 0.0
    for e in grid.events:
        uss += e.amplitude / K if e.y_map == "yr" else -e.amplitude
        out.append(uss)
    return out


def _window_integrals(grid: _Grid, steps: NDArray, f_q: NDArray, K: float) -> NDArray:
    """Graded-rule integrals on ``[t_e, t_e + t_short]``: rows ITAE, energy, deviation."""
    m = steps.shape[0]
    out = np.zeros((3, m))
    phases = _steady_controls(grid, K)
    for e, (tw, rw, earlier), uss in zip(grid.events, grid.window, phases, strict=True):
        iy, iu = grid.maps.index(e.y_map), grid.maps.index(e.u_map)
        yw = np.zeros((m, tw.size)) + e.amplitude * f_q[:, iy]
        uw = np.zeros((m, tw.size)) + e.amplitude * f_q[:, iu]
        for other, x in earlier:
            yw += other.amplitude * _lagrange4(steps[:, grid.maps.index(other.y_map)], x)
            uw += other.amplitude * _lagrange4(steps[:, grid.maps.index(other.u_map)], x)
        du = uw - uss
        # integrands of all designs at once (elementwise); the dot products
        # stay one per design, so that each is BLAS's ddot of that row alone
        f = (np.abs(rw - yw) * tw, uw * uw, du * du)
        for j in range(3):
            for i in range(m):
                out[j, i] += float(np.dot(grid.w_q, f[j][i]))
    return out


def _grid_integrals(
    grid: _Grid, y: NDArray, u: NDArray, K: float, window: NDArray, ws: _Workspace
) -> tuple[NDArray, NDArray]:
    """Add the Simpson integrals beyond the windows to ``window``; their error estimates.

    Returns rows ITAE, energy, deviation energy and ``integral |u| dt`` (the
    last without window part), and the step-halving estimates of the first three.
    """
    m = y.shape[0]
    phases = _steady_controls(grid, K)
    val = np.concatenate([window, np.zeros((1, m))])
    err = np.zeros((3, m))
    # the four integrands as rows of one array, so that each segment takes one
    # Simpson call; the deviation row is filled segment by segment
    f = ws.get("integrands", (4, m, grid.n_grid))
    np.abs(np.subtract(grid.ref, y, out=f[0]), out=f[0])
    np.multiply(f[0], grid.t, out=f[0])
    np.multiply(u, u, out=f[1])
    np.abs(u, out=f[3])
    for (lo, hi), uss in zip(grid.segments, phases, strict=True):
        du = np.subtract(u[:, lo : hi + 1], uss, out=f[2, :, lo : hi + 1])
        np.multiply(du, du, out=du)
        v, e = _simpson_rows(f[:, :, lo : hi + 1], grid.dt)
        val += v
        err += e[:3]
    return val, err


def _estimates(
    grid: _Grid, dis: NDArray, values: NDArray, simpson_err: NDArray, abs_u: NDArray
) -> list[ErrorEstimate]:
    """Fold the inversion disagreement into the integrals' error estimates."""
    ev = grid.events
    iy = [grid.maps.index(e.y_map) for e in ev]
    iu = [grid.maps.index(e.u_map) for e in ev]
    t0, t1 = (ev[0].time if ev else 0.0), grid.t[-1]
    out = []
    for i in range(dis.shape[0]):
        ey = [abs(e.amplitude) * dis[i, j] for e, j in zip(ev, iy, strict=True)]
        eu = [abs(e.amplitude) * dis[i, j] for e, j in zip(ev, iu, strict=True)]
        sy, su = sum(ey), sum(eu)
        inv = (sy * (t1 * t1 - t0 * t0) / 2.0, su * (2.0 * abs_u[i] + su * (t1 - t0)))
        rel = [(simpson_err[j, i] + inv[j]) / values[j, i] if values[j, i] else 0.0
               for j in (0, 1)]
        out.append(ErrorEstimate(max(ey, default=0.0), max(eu, default=0.0), *rel))
    return out


def _exact_chunk(
    grid: _Grid, blocks: _Blocks, kp: NDArray, ki: NDArray, lam: NDArray, K: float,
    ws: _Workspace, scenario: Scenario | None,
) -> list[ExactResult]:
    """The results of one chunk; with a ``scenario``, its step metrics instead of signals."""
    F = _transforms(grid, blocks, kp, ki, lam, ws)
    # Python's pow, not numpy's: numpy's vectorised power may differ by an ulp
    jump = np.array([a**b for a, b in zip(kp.tolist(), lam.tolist(), strict=True)])
    steps, f_q, dis = _invert(grid, F, jump, ws)
    y, u = _signals(grid, steps, ws)
    win = _window_integrals(grid, steps, f_q, K)
    totals, err = _grid_integrals(grid, y, u, K, win, ws)
    est = _estimates(grid, dis, totals, err, totals[3])
    k = grid.k
    if scenario is not None:
        # from the workspace's rows: no copies of y and u
        sm = step_metrics_batch(scenario.time(), y[:, ::k], scenario)
        return [ExactResult(None, None, float(totals[0, i]), float(totals[1, i]), est[i],
                            float(totals[2, i]), sm[i]) for i in range(kp.size)]
    return [
        ExactResult(y[i, ::k].copy(), u[i, ::k].copy(), float(totals[0, i]),
                    float(totals[1, i]), est[i], float(totals[2, i]))
        for i in range(kp.size)
    ]


#: Designs per chunk: bounds the engine's working memory, about 2 MB per
#: design at the paper's scenario (so about 32 MB per chunk), which the thread
#: keeps in its workspace between calls. Measured on populations of 30: 16 and
#: 30 equally fast, 8 and 12 about 4 % slower, 1 about 40 % slower.
CHUNK = 16


def exact_batch(
    designs: Sequence[Design],
    plant: Plant,
    model: Plant,
    scenario: Scenario,
    settings: ExactSettings,
    chunk: int = CHUNK,
    *,
    signals: bool = True,
) -> list[ExactResult]:
    """Exact responses and integrals of stable, validated designs, in order.

    Designs are grouped by ``chi`` (each group shares the predictor blocks)
    and processed ``chunk`` at a time. Every design's result depends only on
    that design: the batched arithmetic is elementwise, and every reduction
    runs over one design's samples. With ``signals=False`` the results keep
    the step metrics of ``y`` (:func:`fosp_utils.metrics.step_metrics_batch`)
    instead of ``y`` and ``u``, which spares two copies per design.
    """
    grid = _grid(scenario, settings)
    ws = getattr(_local, "workspace", None) or _Workspace()
    _local.workspace = None  # not shared with a nested call
    out: list[ExactResult | None] = [None] * len(designs)
    by_chi: dict[float, list[int]] = {}
    for i, d in enumerate(designs):
        by_chi.setdefault(d.chi, []).append(i)
    for chi, idx in by_chi.items():
        blocks = _blocks(grid, plant, model, chi)
        for c0 in range(0, len(idx), chunk):
            sel = idx[c0 : c0 + chunk]
            kp = np.array([designs[i].kp for i in sel])
            ki = np.array([designs[i].ki for i in sel])
            lam = np.array([designs[i].lam for i in sel])
            res = _exact_chunk(grid, blocks, kp, ki, lam, plant.K, ws,
                               None if signals else scenario)
            for i, r in zip(sel, res, strict=True):
                out[i] = r
    if ws.nbytes <= _KEEP_BYTES:
        _local.workspace = ws
    return out  # type: ignore[return-value]


def _exact(
    design: Design, plant: Plant, model: Plant, scenario: Scenario, settings: ExactSettings
) -> ExactResult:
    """One design: a batch of one."""
    return exact_batch([design], plant, model, scenario, settings)[0]
