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
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from fosp_utils.exact import (  # noqa: F401  (re-exported: the engine moved to exact.py)
    _NO_ESTIMATE,
    AccuracyWarning,
    ErrorEstimate,
    ExactSettings,
    _exact,
    warn_if_inaccurate,
)
from fosp_utils.metrics import StepMetrics, step_metrics
from fosp_utils.models import Design, Plant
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
class Response:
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
    itae, energy, deviation_energy : float
        The objectives, as in :class:`Evaluation`.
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
    deviation_energy: float = field(default=np.nan, repr=False)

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
    deviation_energy : float
        ``integral (u - u_ss)**2 dt`` over the horizon (s), with ``u_ss`` the
        steady control of each phase (0, then ``r/K`` after the set-point
        step, then ``r/K - d`` after the disturbance; ``K`` the real plant's
        gain); ``inf`` if unstable, NaN for ``method="approx"``.
    """

    itae: float
    energy: float
    stable: bool
    metrics: StepMetrics | None = None
    error: ErrorEstimate = _NO_ESTIMATE
    stability: StabilityResult | None = field(default=None, repr=False)
    deviation_energy: float = np.nan


def _check_inputs(
    kp: float, ki: float, lam: float, chi: float, plant: Plant, model: Plant | None, method: str
) -> tuple[Design, Plant, Plant]:
    if not isinstance(plant, Plant):
        raise ValueError(f"plant must be a fosp_utils.Plant, got {type(plant).__name__}")
    if model is not None and not isinstance(model, Plant):
        raise ValueError(f"model must be a fosp_utils.Plant or None, got {type(model).__name__}")
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    design = Design(kp, ki, lam, chi)
    model = plant if model is None else model
    design.check_chi(model)
    return design, plant, model


def _stability(design: Design, plant: Plant, model: Plant) -> StabilityResult:
    return check_stability(design.kp, design.ki, design.lam, design.chi, plant, model)


# --------------------------------------------------------------------------- public API


def simulate(
    kp: float,
    ki: float,
    lam: float,
    chi: float,
    plant: Plant | None = None,
    model: Plant | None = None,
    method: str = "exact",
    scenario: Scenario = PAPER_SCENARIO,
    settings: ExactSettings | None = None,
    approx_settings: object | None = None,
) -> Response:
    """Simulate the scenario for one design.

    Parameters
    ----------
    kp, ki : float
        Gains of the inner PI, > 0 (``ki`` in 1/s).
    lam : float
        Controller order, in (0, 2).
    chi : float
        Predictor order, in (0, model.n].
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

    Examples
    --------
    >>> from fosp_utils import Plant, simulate
    >>> resp = simulate(0.5, 0.02, 1.0, 0.8, plant=Plant())
    >>> round(float(resp.y[-1]), 4)   # recovered after the load of 5 at 500 s
    1.0
    """
    plant = Plant() if plant is None else plant
    design, plant, model = _check_inputs(kp, ki, lam, chi, plant, model, method)
    if not isinstance(scenario, Scenario):
        raise ValueError(f"scenario must be a fosp_utils.scenario.Scenario, got {scenario!r}")
    t = scenario.time()
    r, d = scenario.reference(t), scenario.disturbance(t)
    stab = _stability(design, plant, model)

    def response(y, u, stable, error, j1, j2):
        return Response(t, y, u, r, d, design, plant, model, scenario, method, stable, error,
                        j1, j2, stab)

    def unbounded():
        nan = np.full_like(t, np.nan)
        return replace(response(nan, nan.copy(), False, _NO_ESTIMATE, np.inf, np.inf),
                       deviation_energy=np.inf)

    if not stab.stable:
        return unbounded()
    if method == "exact":
        settings = ExactSettings() if settings is None else settings
        res = _exact(design, plant, model, scenario, settings)
        warn_if_inaccurate(res.error)
        return replace(response(res.y, res.u, True, res.error, res.itae, res.energy),
                       deviation_energy=res.deviation_energy)
    from fosp_utils.approx_sim import UnstableApproximationError, simulate_approx

    try:
        res = simulate_approx(kp, ki, lam, chi, plant, model, scenario, approx_settings)
    except UnstableApproximationError:
        # Stable as an irrational loop, unstable once approximated: the
        # approximate route has no finite score for it.
        return unbounded()
    # res.energy integrates u^2 exactly between samples (the thin layer after the
    # set-point step is lost by a grid trapezoid); ITAE has no such layer.
    return response(res.y, res.u, True, _NO_ESTIMATE, res.itae, res.energy)


def evaluate(
    kp: float,
    ki: float,
    lam: float,
    chi: float,
    plant: Plant | None = None,
    model: Plant | None = None,
    method: str = "exact",
    scenario: Scenario = PAPER_SCENARIO,
    settings: ExactSettings | None = None,
    approx_settings: object | None = None,
) -> Evaluation:
    """ITAE and control energy of one design (paper, Eq. 10-11).

    Takes the arguments of :func:`simulate`. An unstable design returns
    ``stable=False`` and ``inf`` for both objectives.

    Examples
    --------
    >>> from fosp_utils import evaluate
    >>> ev = evaluate(0.5, 0.02, 1.0, 0.8)
    >>> ev.stable, ev.itae > 0, ev.energy > 0
    (True, True, True)
    """
    resp = simulate(kp, ki, lam, chi, plant, model, method, scenario, settings, approx_settings)
    if not resp.stable:
        return Evaluation(np.inf, np.inf, False, None, resp.error, resp.stability, np.inf)
    return Evaluation(resp.itae, resp.energy, True, resp.metrics(), resp.error, resp.stability,
                      resp.deviation_energy)
