"""Plain indices of one simulated response, for reading a design off its time plot.

These complement the objectives ITAE and energy with what a control engineer
reads off ``y(t)`` and ``u(t)`` on a set-point-then-load scenario
(:mod:`fosp_utils.scenario`; times in seconds, ``e = r - y``):

``rise_time_90``
    Time after the set-point step ``t_r`` at which ``y`` first reaches 90 %
    of the set point, before the load at ``t_d``; ``inf`` if it never does.
``overshoot``
    Largest excess of ``y`` over the set point before the load, as a
    fraction of ``|r|`` (0 if none); :func:`fosp_utils.metrics.step_metrics`
    gives it in per cent.
``peak_deviation``
    Largest ``|e|`` from the load on (as in :func:`~fosp_utils.metrics.step_metrics`).
``final_error``
    ``|e(t_end)|``: whether the design has rejected the load by the end.
``tv_tracking``, ``tv_disturbance``
    Total variation of ``u``, the sum of ``|u[k+1] - u[k]|`` on the grid,
    strictly between the steps and strictly after the load. The samples at
    the step times are left out, so the jump of ``u`` at the set-point step
    does not count; what is left measures how much the actuator moves.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from fosp_utils.metrics import step_metrics
from fosp_utils.scenario import PAPER_SCENARIO, Scenario

__all__ = ["ResponseIndices", "response_indices"]


class ResponseIndices(NamedTuple):
    """Indices of one response; see the module docstring for definitions and units."""

    rise_time_90: float
    overshoot: float
    peak_deviation: float
    final_error: float
    tv_tracking: float
    tv_disturbance: float


def response_indices(
    t: ArrayLike, y: ArrayLike, u: ArrayLike, scenario: Scenario = PAPER_SCENARIO
) -> ResponseIndices:
    """Rise time, overshoot, load peak, final error and actuator travel of one response.

    Parameters
    ----------
    t : array_like
        Uniform time grid in seconds, increasing.
    y, u : array_like
        Output and controller output on ``t``.
    scenario : Scenario
        Step times and amplitudes (default the paper's); ``r`` must be nonzero.

    Returns
    -------
    ResponseIndices

    Raises
    ------
    ValueError
        If the arrays differ in shape or are not 1-D, or ``scenario.r`` is 0.
    """
    t, y, u = (np.asarray(a, dtype=float) for a in (t, y, u))
    if t.ndim != 1 or t.size < 2 or y.shape != t.shape or u.shape != t.shape:
        raise ValueError(f"t, y and u must be 1-D of equal length >= 2, got shapes "
                         f"{t.shape}, {y.shape}, {u.shape}")
    if scenario.r == 0:
        raise ValueError("scenario.r must be nonzero for a rise time")
    base = step_metrics(t, y, scenario)
    track = (t > scenario.t_r) & (t < scenario.t_d)
    load = t > scenario.t_d
    reached = np.flatnonzero(track & (np.sign(scenario.r) * y >= 0.9 * abs(scenario.r)))
    rise = float(t[reached[0]] - scenario.t_r) if reached.size else float("inf")
    return ResponseIndices(
        rise_time_90=rise,
        overshoot=base.overshoot / 100.0,
        peak_deviation=base.peak_deviation,
        final_error=float(abs(scenario.r - y[-1])),
        tv_tracking=float(np.abs(np.diff(u[track])).sum()),
        tv_disturbance=float(np.abs(np.diff(u[load])).sum()),
    )
