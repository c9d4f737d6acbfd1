"""Time responses and objectives of the fractional Smith-like loop.

``method="exact"`` (the default) computes the responses of the irrational
loop with no rational approximation. The loop is linear, so the output and
control signal of the scenario are sums of shifted step responses of the four
closed-loop maps ``Y/R``, ``U/R``, ``Y/D`` and ``U/D``
(:func:`fosp_utils.models.loop_responses`), and each step response is the
inverse Laplace transform of ``H(s)/s``:

* for ``t >= t_short`` (2 s by default) by the tail-corrected damped Fourier
  series on the output grid (:class:`fosp_utils.invlap.FourierSeries`);
* for ``t < t_short`` by the fixed Talbot contour
  (:class:`fosp_utils.invlap.Talbot`), which also resolves the layer in which
  ``u`` collapses from ``kp**lam`` after the set-point step, however thin.

Both methods are evaluated on a few grid points just above ``t_short``; their
largest disagreement there is reported as the inversion error estimate.

ITAE and energy are integrated by Simpson's rule on the grid, except on the
first ``t_short`` seconds after each step, where a graded Gauss-Legendre rule
(logarithmic panels down to ``1e-16 t_short``, then linear panels) is
evaluated with Talbot values. The Simpson part carries an error estimate
from the same rule at twice the spacing.

``method="approx"`` simulates rational approximations of the fractional
blocks with python-control, as the paper did in Simulink; see
:mod:`fosp_utils.approx_sim`.

Unstable designs are detected first (:mod:`fosp_utils.stability`); they are
never simulated and score ``inf``.

Both public functions take a :class:`~fosp_utils.models.Design` or the four
numbers ``kp, ki, lam, chi`` (see :func:`fosp_utils.models.as_design`); the
results are the same floats either way. A :class:`Response` converts to
python-control's ``TimeResponseData`` (:class:`fosp_utils.lti.TimeResult`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from fosp_utils.approx import ApproxSettings
from fosp_utils.invlap import FourierSeries, Talbot
from fosp_utils.lti import TimeResult
from fosp_utils.metrics import StepMetrics, step_metrics, trapezoid
from fosp_utils.models import Design, Plant, _plants, as_design, loop_responses
from fosp_utils.scenario import PAPER_SCENARIO, Scenario
from fosp_utils.stability import StabilityResult, check_stability

__all__ = [
    "ExactSettings",
    "ErrorEstimate",
    "Response",
    "Evaluation",
    "simulate",
    "evaluate",
    "METHODS",
]

#: Simulation methods accepted by :func:`simulate` and :func:`evaluate`.
METHODS = ("exact", "approx")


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
    and Fourier inversions on their overlap (scaled by the step amplitudes);
    ``itae`` and ``energy`` are relative error estimates of the Simpson part
    of each integral. All are NaN for other methods.
    """

    y: float
    u: float
    itae: float
    energy: float

    def worst(self) -> float:
        """Largest of the four estimates (NaN if any is NaN)."""
        return max(self)


_NO_ESTIMATE = ErrorEstimate(np.nan, np.nan, np.nan, np.nan)


@dataclass(frozen=True)
class Response(TimeResult):
    """Time response of one design in one scenario.

    Attributes
    ----------
    t : ndarray
        Uniform time grid in seconds, ``0 .. t_end``.
    y, u : ndarray
        Plant output and controller output on ``t`` (``u`` right-continuous at
        the set-point step, where it jumps by ``r kp**lam``). The plant input
        is ``u + d``.
    r, d : ndarray
        Set point and input disturbance on ``t``.
    stable : bool
        Closed-loop stability. An unstable design has ``y`` and ``u`` filled
        with NaN: its response is unbounded.
    error : ErrorEstimate
        Self-check of the exact method.
    stability : StabilityResult
        The exact loop's stability check (zero count, margins), computed once
        here so that callers needing margins need not repeat it.
    """

    t: NDArray[np.float64]
    y: NDArray[np.float64]
    u: NDArray[np.float64]
    r: NDArray[np.float64]
    d: NDArray[np.float64]
    design: Design
    plant: Plant
    model: Plant
    scenario: Scenario
    method: str
    stable: bool
    error: ErrorEstimate = _NO_ESTIMATE
    itae: float = field(default=np.nan, repr=False)
    energy: float = field(default=np.nan, repr=False)
    stability: StabilityResult | None = field(default=None, repr=False)

    def metrics(self, band: float = 0.02) -> StepMetrics:
        """Tracking and disturbance indices (:func:`fosp_utils.metrics.step_metrics`)."""
        return step_metrics(self.t, self.y, self.scenario, band)


@dataclass(frozen=True)
class Evaluation:
    """The two objectives of the paper for one design, plus diagnostics.

    Attributes
    ----------
    itae : float
        ``J1 = integral |r - y| t dt`` over the horizon (s^2); ``inf`` if unstable.
    energy : float
        ``J2 = integral u^2 dt`` over the horizon (s); ``inf`` if unstable.
    stable : bool
    metrics : StepMetrics or None
        Tracking and disturbance indices (None if unstable).
    error : ErrorEstimate
    stability : StabilityResult
        As in :class:`Response`.
    """

    itae: float
    energy: float
    stable: bool
    metrics: StepMetrics | None = None
    error: ErrorEstimate = _NO_ESTIMATE
    stability: StabilityResult | None = field(default=None, repr=False)


def _check_inputs(
    func: str,
    design: Design | float,
    args: tuple,
    plant: Plant | None,
    model: Plant | None,
    method: str,
    scenario: Scenario,
    settings: ExactSettings | None,
    approx_settings: ApproxSettings | None,
    numbers: dict[str, float],
) -> tuple[Design, Plant, Plant]:
    """Validate the arguments of :func:`simulate`; each error names its parameter."""
    design, rest = as_design(func, design, args, 2, numbers)
    plant, model = _plants(func, rest, plant, model)
    if method not in METHODS:
        raise ValueError(f"method must be one of {tuple(METHODS)}, got {method!r}")
    if not isinstance(scenario, Scenario):
        raise ValueError(f"scenario must be a fosp_utils.Scenario, got {scenario!r}")
    if settings is not None and not isinstance(settings, ExactSettings):
        raise ValueError(f"settings must be a fosp_utils.ExactSettings or None, got {settings!r}")
    if approx_settings is not None and not isinstance(approx_settings, ApproxSettings):
        raise ValueError(
            f"approx_settings must be a fosp_utils.approx.ApproxSettings or None, "
            f"got {approx_settings!r}"
        )
    model = plant if model is None else model
    design.check_chi(model)
    return design, plant, model


def _stability(design: Design, plant: Plant, model: Plant) -> StabilityResult:
    return check_stability(design.kp, design.ki, design.lam, design.chi, plant, model)


# --------------------------------------------------------------------------- exact engine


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
    lin = np.linspace(tau_c, t_short, settings.linear_panels + 1)
    for lo, hi in zip(lin[:-1], lin[1:], strict=True):
        nodes.append(0.5 * (hi + lo) + 0.5 * (hi - lo) * x)
        weights.append(0.5 * (hi - lo) * w)
    return np.concatenate(nodes), np.concatenate(weights)


def _events(scenario: Scenario) -> list[_Event]:
    dt = scenario.dt
    ev = []
    if scenario.r != 0.0:
        ev.append(_Event(scenario.t_r, round(scenario.t_r / dt), scenario.r, "yr", "ur"))
    if scenario.d != 0.0:
        ev.append(_Event(scenario.t_d, round(scenario.t_d / dt), scenario.d, "yd", "ud"))
    return ev


def _lagrange4(f: NDArray[np.float64], x: NDArray[np.float64]) -> NDArray[np.float64]:
    """Cubic Lagrange interpolation of grid samples ``f[k]`` at fractional indices ``x``."""
    i = np.clip(np.floor(x).astype(int) - 1, 0, f.size - 4)
    p = x - i
    f0, f1, f2, f3 = f[i], f[i + 1], f[i + 2], f[i + 3]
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


def _exact(
    design: Design, plant: Plant, model: Plant, scenario: Scenario, settings: ExactSettings
) -> tuple[NDArray, NDArray, float, float, ErrorEstimate]:
    dt = scenario.dt
    js = settings.t_short / dt
    if abs(js - round(js)) > 1e-9 * max(js, 1.0):
        raise ValueError(
            f"t_short = {settings.t_short} must be an integer multiple of dt = {dt}"
        )
    js = round(js)
    events = _events(scenario)
    n_grid = scenario.n_steps + 1
    times = [e.time for e in events] + [scenario.t_end]
    for a, b in zip(times[:-1], times[1:], strict=True):
        if b - a < settings.t_short:
            raise ValueError(
                f"events at {a} s and {b} s are closer than t_short = {settings.t_short} s; "
                "the exact method needs them at least t_short apart"
            )

    n_tau = n_grid - min((e.index for e in events), default=0)
    L = 1 << int(np.ceil(np.log2(2 * max(n_tau, js + settings.check_points + 4))))
    fourier = FourierSeries(dt, L, aliasing=settings.aliasing, tail_terms=settings.tail_terms)
    talbot = Talbot(settings.talbot_nodes)
    tau_grid = dt * np.arange(1, js + settings.check_points)
    tau_q, w_q = _window_rule(settings.t_short, settings)
    tau_t = np.concatenate([tau_grid, tau_q])

    s_f = fourier.nodes()
    s_t = talbot.nodes(tau_t)
    s_all = np.concatenate([s_f, s_t.ravel()])
    lr = loop_responses(s_all, design.kp, design.ki, design.lam, design.chi, plant, model)
    inv_s = 1.0 / s_all
    maps = sorted({m for e in events for m in (e.y_map, e.u_map)})
    F = np.stack([getattr(lr, m) * inv_s for m in maps])
    nf = s_f.size
    # H(inf) of each map: u jumps by kp^lam at the set-point step. The tail
    # correction's error scales with |F| at the band edge, so invert H - H(inf)
    # (and add the step back exactly) when that is smaller there: when the
    # collapse of u is resolved by the grid, not when it is far thinner.
    jump = {"ur": design.kp**design.lam}
    J = np.array([jump.get(m, 0.0) for m in maps])[:, None]
    n_edge = fourier.L // 2
    edge = np.abs(F[:, n_edge])
    J[np.abs(F[:, n_edge] - J[:, 0] * inv_s[n_edge]) >= edge] = 0.0
    f_fourier = fourier.combine(F[:, :nf] - J * inv_s[:nf], n_tau) + J
    f_talbot = talbot.combine(tau_t, F[:, nf:].reshape(len(maps), *s_t.shape))
    n_tg = tau_grid.size
    f_tgrid, f_q = f_talbot[:, :n_tg], f_talbot[:, n_tg:]

    # Step responses on the grid: value at 0+, Talbot below t_short, Fourier above.
    steps = {}
    disagreement = {}
    for i, m in enumerate(maps):
        f = f_fourier[i].copy()
        f[0] = jump.get(m, 0.0)
        f[1:js] = f_tgrid[i, : js - 1]
        overlap = slice(js, js + settings.check_points)
        disagreement[m] = float(np.max(np.abs(f_tgrid[i, js - 1 :] - f_fourier[i, overlap])))
        steps[m] = f

    y = np.zeros(n_grid)
    u = np.zeros(n_grid)
    for e in events:
        k = n_grid - e.index
        y[e.index :] += e.amplitude * steps[e.y_map][:k]
        u[e.index :] += e.amplitude * steps[e.u_map][:k]

    # Objectives: graded rule on each window [t_e, t_e + t_short], trapezoid elsewhere.
    def window_values(e: _Event) -> tuple[NDArray, NDArray, NDArray]:
        t = e.time + tau_q
        yw, uw = np.zeros_like(t), np.zeros_like(t)
        for other in events:
            if other is e:
                yw += other.amplitude * f_q[maps.index(other.y_map)]
                uw += other.amplitude * f_q[maps.index(other.u_map)]
            elif other.time < e.time:
                x = (t - other.time) / dt
                yw += other.amplitude * _lagrange4(steps[other.y_map], x)
                uw += other.amplitude * _lagrange4(steps[other.u_map], x)
        return t, yw, uw

    itae_val = energy_val = 0.0
    for e in events:
        t, yw, uw = window_values(e)
        itae_val += float(np.dot(w_q, np.abs(scenario.reference(t) - yw) * t))
        energy_val += float(np.dot(w_q, uw * uw))
    t_grid = scenario.time()
    itae_integrand = np.abs(scenario.reference(t_grid) - y) * t_grid
    energy_integrand = u * u
    itae_err = energy_err = 0.0
    bounds = [e.index + js for e in events]
    ends = [e.index for e in events[1:]] + [n_grid - 1]
    for lo, hi in zip(bounds, ends, strict=True):
        v, err = _simpson(itae_integrand[lo : hi + 1], dt)
        itae_val += v
        itae_err += err
        v, err = _simpson(energy_integrand[lo : hi + 1], dt)
        energy_val += v
        energy_err += err

    amp = {m: abs(e.amplitude) for e in events for m in (e.y_map, e.u_map)}
    est = ErrorEstimate(
        y=max((amp[m] * disagreement[m] for m in maps if m[0] == "y"), default=0.0),
        u=max((amp[m] * disagreement[m] for m in maps if m[0] == "u"), default=0.0),
        itae=itae_err / itae_val if itae_val else 0.0,
        energy=energy_err / energy_val if energy_val else 0.0,
    )
    return y, u, itae_val, energy_val, est


# --------------------------------------------------------------------------- public API


def simulate(
    design: Design | float | None = None,
    *args: float | Plant | None,
    plant: Plant | None = None,
    model: Plant | None = None,
    method: str = "exact",
    scenario: Scenario = PAPER_SCENARIO,
    settings: ExactSettings | None = None,
    approx_settings: ApproxSettings | None = None,
    **numbers: float,
) -> Response:
    """Simulate the scenario for one design.

    Called as ``simulate(design, plant=..., model=..., method=...)`` with a
    :class:`~fosp_utils.models.Design`, or as ``simulate(kp, ki, lam, chi,
    plant=..., ...)``; both give the same result bit for bit. ``plant`` and
    ``model`` may also be given by position after the design; every other
    option is keyword-only.

    Parameters
    ----------
    design : Design
        ``Design(kp, ki, lam, chi)``: gains of the inner PI, > 0 (``ki`` in
        1/s), controller order in (0, 2), predictor order in (0, model.n].
        Or ``kp``, followed by ``ki, lam, chi``, by position or keyword.
    plant : Plant, optional
        The real plant; default the paper's ``1/(20 s + 1)**4``.
    model : Plant or None
        The predictor's model; ``None`` means a perfect model.
    method : {"exact", "approx"}
        Exact irrational loop, or the paper's route through rational
        approximations (:mod:`fosp_utils.approx_sim`).
    scenario : Scenario
        Steps and horizon; default the paper's.
    settings : ExactSettings, optional
        Numerical settings of the exact method.
    approx_settings : fosp_utils.approx.ApproxSettings, optional
        Settings of the approximate method.

    Returns
    -------
    Response

    Raises
    ------
    ValueError
        For any bad argument, naming it and its allowed range.

    Examples
    --------
    >>> from fosp_utils import Design, Plant, simulate
    >>> resp = simulate(Design(0.5, 0.02, 1.0, 0.8), plant=Plant())
    >>> round(float(resp.y[-1]), 4)   # recovered after the load of 5 at 500 s
    1.0
    """
    design, plant, model = _check_inputs(
        "simulate", design, args, plant, model, method, scenario, settings, approx_settings,
        numbers,
    )
    t = scenario.time()
    r, d = scenario.reference(t), scenario.disturbance(t)
    stab = _stability(design, plant, model)

    def response(y, u, stable, error, j1, j2):
        return Response(t, y, u, r, d, design, plant, model, scenario, method, stable, error,
                        j1, j2, stab)

    def unbounded():
        nan = np.full_like(t, np.nan)
        return response(nan, nan.copy(), False, _NO_ESTIMATE, np.inf, np.inf)

    if not stab.stable:
        return unbounded()
    if method == "exact":
        settings = ExactSettings() if settings is None else settings
        y, u, j1, j2, est = _exact(design, plant, model, scenario, settings)
        return response(y, u, True, est, j1, j2)
    from fosp_utils.approx_sim import UnstableApproximationError, simulate_approx

    try:
        res = simulate_approx(design, plant=plant, model=model, scenario=scenario,
                              settings=approx_settings)
    except UnstableApproximationError:
        # Stable as an irrational loop, unstable once approximated: the
        # approximate route has no finite score for it.
        return unbounded()
    # res.energy integrates u^2 exactly between samples (the thin layer after the
    # set-point step is lost by a grid trapezoid); ITAE has no such layer.
    return response(res.y, res.u, True, _NO_ESTIMATE, res.itae, res.energy)


def evaluate(
    design: Design | float | None = None,
    *args: float | Plant | None,
    plant: Plant | None = None,
    model: Plant | None = None,
    method: str = "exact",
    scenario: Scenario = PAPER_SCENARIO,
    settings: ExactSettings | None = None,
    approx_settings: ApproxSettings | None = None,
    **numbers: float,
) -> Evaluation:
    """ITAE and control energy of one design (paper, Eq. 10-11).

    Takes the arguments of :func:`simulate`: ``evaluate(design, plant=...,
    model=..., method=...)`` or ``evaluate(kp, ki, lam, chi, plant=..., ...)``.
    An unstable design returns ``stable=False`` and ``inf`` for both
    objectives.

    Examples
    --------
    >>> from fosp_utils import Design, evaluate
    >>> ev = evaluate(Design(0.5, 0.02, 1.0, 0.8))
    >>> ev.stable, ev.itae > 0, ev.energy > 0
    (True, True, True)
    """
    resp = simulate(design, *args, plant=plant, model=model, method=method, scenario=scenario,
                    settings=settings, approx_settings=approx_settings, **numbers)
    if not resp.stable:
        return Evaluation(np.inf, np.inf, False, None, resp.error, resp.stability)
    return Evaluation(resp.itae, resp.energy, True, resp.metrics(), resp.error, resp.stability)
