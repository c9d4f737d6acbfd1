"""Peak sensitivity Ms of the exact loop: a robustness index for one design or a table of them.

The sensitivity of the loop of Fig. 1 is ``S = 1 / (1 + L)`` with
``L = Gc (G + G3)``, the open loop whose characteristic function is
``1 + L`` (:func:`fosp_utils.lti.loop_frd`). Its peak over frequency,

    Ms = max over omega > 0 of |S(i omega)| = 1 / min |1 + L(i omega)|,

is the inverse of the distance of the Nyquist curve of ``L`` from -1. It
bounds the usual margins from below (gain margin >= Ms / (Ms - 1), phase
margin >= 2 arcsin(1 / (2 Ms))); Ms <= 2 is a common design limit (gain
margin at least 2, phase margin at least about 29 degrees).

The fractional loop has no transfer function, so the peak is found on a
logarithmic grid of the exact frequency response and then refined by a
bounded scalar search between the two grid neighbours of the largest
sample. ``tests/sensitivity_test.py`` checks it against python-control's
stability margin of integer-order loops and against a dense brute-force grid
of a fractional loop.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import minimize_scalar

from fosp_utils.models import Design, Plant, _plants, as_design, loop_responses

__all__ = ["SensitivityPeak", "peak_sensitivity", "peak_sensitivities", "MS_OMEGA"]

#: Default search grid in rad/s: 801 points from 1e-6 to 1e2 rad/s (100 per
#: decade), which holds the sensitivity peak of every design in the GA's box
#: (|S| tends to 0 at low and to 1 at high frequency).
MS_OMEGA: NDArray[np.float64] = np.logspace(-6.0, 2.0, 801)


@dataclass(frozen=True)
class SensitivityPeak:
    """Outcome of :func:`peak_sensitivity`.

    Attributes
    ----------
    ms : float
        Supremum of ``|1 / (1 + L(i omega))|`` over ``omega > 0``
        (dimensionless, >= 1 because ``|S| -> 1`` at high frequency);
        ``inf`` for an unstable design.
    omega : float
        Frequency of the peak in rad/s; ``inf`` when ``|S|`` stays below 1
        at every finite frequency (its supremum is then the limit 1 at
        infinite frequency), NaN for an unstable design.
    stable : bool
        Closed-loop stability by :func:`fosp_utils.stability.check_stability`
        (or as asserted by the caller with ``check=False``).
    """

    ms: float
    omega: float
    stable: bool


def _abs_s(w: NDArray[np.float64], design: Design, plant: Plant, model: Plant | None) -> NDArray:
    lr = loop_responses(1j * w, design, plant=plant, model=model)
    perfect = model is None or model == plant
    L = lr.Gc * lr.Gp1 if perfect else lr.Gc * (lr.G + lr.G3)
    return 1.0 / np.abs(1.0 + L)


def peak_sensitivity(
    design: Design | float | None = None,
    *args: float | Plant | None,
    plant: Plant | None = None,
    model: Plant | None = None,
    omega: ArrayLike | None = None,
    check: bool = True,
    **numbers: float,
) -> SensitivityPeak:
    """Peak sensitivity ``Ms`` of the exact loop of one design.

    Called as ``peak_sensitivity(design, plant, model)`` or with
    ``kp, ki, lam, chi`` in place of the design.

    Parameters
    ----------
    design : Design
        The controller and predictor (or ``kp`` followed by ``ki, lam, chi``).
    plant : Plant, optional
        Real plant; default the paper's ``1/(20 s + 1)**4``.
    model : Plant or None
        The predictor's model; ``None``: a perfect model.
    omega : array_like, optional
        Increasing search grid in rad/s; default :data:`MS_OMEGA`.
    check : bool
        Decide stability with :func:`fosp_utils.stability.check_stability`
        first (default). ``False`` skips it: the caller vouches that the
        design is stable, e.g. because the exact sweep gave it finite
        objectives (it scores unstable designs ``inf``).

    Returns
    -------
    SensitivityPeak
        ``ms = inf`` when the design is unstable: a peak of ``|S|`` on the
        axis says nothing about an unstable loop.
    """
    design, rest = as_design("peak_sensitivity", design, args, 2, numbers)
    plant, model = _plants("peak_sensitivity", rest, plant, model)
    if check:
        from fosp_utils.stability import check_stability

        if not check_stability(design, plant=plant, model=model).stable:
            return SensitivityPeak(math.inf, math.nan, False)
    w = MS_OMEGA if omega is None else np.asarray(omega, dtype=float)
    if w.ndim != 1 or w.size < 3 or not np.all(np.isfinite(w)) or not np.all(w > 0) \
            or not np.all(np.diff(w) > 0):
        raise ValueError("omega must be a strictly increasing 1-d array of at least 3 finite "
                         "frequencies > 0 (rad/s)")
    mag = _abs_s(w, design, plant, model)
    k = int(np.argmax(mag))
    best, w_best = float(mag[k]), float(w[k])
    lo, hi = math.log(w[max(k - 1, 0)]), math.log(w[min(k + 1, w.size - 1)])
    if hi > lo:
        r = minimize_scalar(
            lambda x: -float(_abs_s(np.array([math.exp(x)]), design, plant, model)[0]),
            bounds=(lo, hi), method="bounded", options={"xatol": 1e-9})
        if -r.fun > best:
            best, w_best = float(-r.fun), math.exp(float(r.x))
    if best < 1.0:
        # G + G3 is strictly proper, so |S| -> 1 as omega -> inf: without an
        # interior peak above 1 the supremum is that limit.
        best, w_best = 1.0, math.inf
    return SensitivityPeak(best, w_best, True)


def peak_sensitivities(
    table: Mapping[str, ArrayLike],
    *,
    plant: Plant | None = None,
    model: Plant | None = None,
    check: bool = True,
) -> NDArray[np.float64]:
    """``Ms`` of every row of a tidy table of designs (columns ``kp, ki, lam, chi``).

    Parameters
    ----------
    table : mapping
        E.g. :meth:`fosp_utils.results.Sweep.table`. With ``check=False``
        a row whose objective ``itae`` is not finite (the sweep's mark of an
        unstable design) is given ``inf`` without computing.
    plant, model, check
        As in :func:`peak_sensitivity`.

    Returns
    -------
    ndarray
        One ``Ms`` per row; ``inf`` for unstable designs. About 1 ms per
        design with ``check=False``, a few ms more with the check.
    """
    cols = [np.asarray(table[c], dtype=float) for c in ("kp", "ki", "lam", "chi")]
    finite = (np.isfinite(np.asarray(table["itae"], dtype=float)) if "itae" in table
              else np.ones(len(cols[0]), bool))
    out = np.full(len(cols[0]), math.inf)
    for i in range(len(out)):
        if check or finite[i]:
            d = Design(*(float(c[i]) for c in cols))
            out[i] = peak_sensitivity(d, plant=plant, model=model, check=check).ms
    return out
