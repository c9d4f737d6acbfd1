"""The high-gain limit of the loop, and the ITAE it sets for each predictor order.

With the predictor's characteristic function ``Delta = 1 + Gc (G + G3)`` and
``G3 = Gp1 - Gm`` (``Gm = Gp1 Gp2`` the model), the closed-loop maps are

* ``Y/R = G Gc / Delta``  and  ``Y/D = G (1 + Gc G3) / Delta``.

Let the controller gain grow without bound (``kp`` and ``ki`` scaled up
together: ``Gc = c**lam (kp + ki/s)**lam``, ``c -> inf``). Wherever the limit
loop is stable the maps tend to

* ``Y/R -> G / (G + G3)``  and  ``Y/D -> G G3 / (G + G3)``,

whatever ``lam``. With a perfect model (``Gm = G``) ``G + G3 = Gp1``, so

* ``Y/R -> G / Gp1 = Gp2 = (Ts+1)**-(n - chi)``,
* ``Y/D -> G (1 - Gp2) = K (Ts+1)**-n - K (Ts+1)**-(2n - chi)``.

The unit-step response of ``(Ts+1)**-m`` is the regularised lower incomplete
gamma function ``P(m, t/T)``, so the limit output of the scenario is

``y(t) = r P(n - chi, (t - t_r)/T) + d K [P(n, (t - t_d)/T) - P(2n - chi, (t - t_d)/T)]``

(each term zero before its step). The slow part ``Gp2`` stays in both paths
whatever the controller does: it is what the predictor leaves outside the
loop. The ITAE of this response depends on ``chi`` (and the plant and
scenario) only; :func:`itae_floor` computes it in closed form, with the
antiderivatives

``int_0^X P(a, x) dx = X P(a, X) - a P(a+1, X)``,
``int_0^X x P(a, x) dx = X**2 P(a, X) / 2 - a (a+1) P(a+2, X) / 2``

between the sign changes of the error, which are found by root bracketing.

A finite-gain design is not bounded by it: ``Y/R = Gp2 T`` with the inner
loop ``T = Gc Gp1 / (1 + Gc Gp1)``, and an inner loop that overshoots can
bring the output to the set point faster than ``Gp2`` alone. Whether the
designs the GA found do so is measured in the book, not assumed here.

Under model mismatch the limit maps are no longer gamma kernels;
:func:`itae_limit` inverts them numerically, after counting the zeros of
``G + G3`` in the right half plane (the poles the high-gain loop tends to):
if there is one, no high-gain design is stable and the limit does not exist.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fosp_utils._validate import check_half_open
from fosp_utils.invlap import FourierSeries
from fosp_utils.models import Plant, plant_response, predictor_responses
from fosp_utils.scenario import PAPER_SCENARIO, Scenario

#: The paper's plant ``1 / (20 s + 1)**4``, the default everywhere here.
_PAPER_PLANT = Plant()

__all__ = ["FloorResult", "limit_output", "itae_floor", "itae_limit", "limit_rhp_zeros"]


@dataclass(frozen=True)
class FloorResult:
    """ITAE of the high-gain limit response, split at the load step.

    Attributes
    ----------
    chi : float
        Predictor order.
    itae : float
        ``tracking + load``, in s^2 times output units.
    tracking : float
        ``int_0^t_d |e| t dt``: the set-point part.
    load : float
        ``int_t_d^t_end |e| t dt``: the load part (it also holds the small
        remainder of the tracking error after ``t_d``).
    stable : bool
        Whether the limit loop is stable (always True with a perfect model
        and ``chi < 2``); ``itae`` etc. are ``inf`` if not.
    """

    chi: float
    itae: float
    tracking: float
    load: float
    stable: bool = True


def _check(chi: float, plant: Plant, scenario: Scenario) -> float:
    if not isinstance(plant, Plant):
        raise ValueError(f"plant must be a Plant, got {type(plant).__name__}")
    if not isinstance(scenario, Scenario):
        raise ValueError(f"scenario must be a Scenario, got {type(scenario).__name__}")
    return check_half_open("chi", chi, 0.0, plant.n)


def _terms(chi: float, plant: Plant, scenario: Scenario) -> list[tuple[float, float, float]]:
    """``(coefficient, gamma order, step time)`` of ``e(t) = r(t) - y(t)``, besides ``r(t)``."""
    n, K = plant.n, plant.K
    terms = [(-scenario.r, n - chi, scenario.t_r)]
    if chi < n:  # with chi = n the load path G (1 - Gp2) vanishes
        terms += [(-scenario.d * K, n, scenario.t_d),
                  (scenario.d * K, 2 * n - chi, scenario.t_d)]
    return terms


def limit_output(t: ArrayLike, chi: float, plant: Plant = _PAPER_PLANT,
                 scenario: Scenario = PAPER_SCENARIO) -> NDArray[np.float64]:
    """Output ``y(t)`` of the high-gain limit with a perfect model (module notes).

    Parameters
    ----------
    t : array_like
        Times in seconds.
    chi : float
        Predictor order, in ``(0, plant.n]``.
    plant : Plant
        The plant, also the predictor's model.
    scenario : Scenario

    Returns
    -------
    ndarray
        ``y`` in output units, the shape of ``t``.
    """
    from scipy.special import gammainc  # scipy on first use: see the package docstring

    chi = _check(chi, plant, scenario)
    t = np.asarray(t, dtype=float)
    y = np.zeros_like(t)
    for c, a, ts in _terms(chi, plant, scenario):
        x = np.maximum(t - ts, 0.0) / plant.T
        # Zero up to and at the step, also for order 0 (chi = n), where P(0, 0) is undefined.
        y -= c * np.where(x > 0, gammainc(a, x), 0.0)
    return y


def _error(t: float, chi: float, plant: Plant, scenario: Scenario) -> float:
    return float(scenario.reference(np.asarray(t)) - limit_output(t, chi, plant, scenario))


def _antiderivative(t: float, terms, r: float, t_r: float, T: float) -> float:
    """``int_0^t e(s) s ds`` of the signed error, from the closed forms."""
    from scipy.special import gammainc

    total = 0.5 * r * max(t * t - t_r * t_r, 0.0) if t > t_r else 0.0
    for c, a, ts in terms:
        if t <= ts:
            continue
        X = (t - ts) / T
        A0 = X * gammainc(a, X) - a * gammainc(a + 1, X)
        A1 = 0.5 * X * X * gammainc(a, X) - 0.5 * a * (a + 1) * gammainc(a + 2, X)
        total += c * T * (ts * A0 + T * A1)
    return total


def _abs_integral(lo: float, hi: float, chi: float, plant: Plant, scenario: Scenario,
                  samples: int) -> float:
    """``int_lo^hi |e| t dt`` on an interval where ``e`` is smooth."""
    from scipy.optimize import brentq

    # Sign changes: bracket on a grid graded towards lo (the error moves
    # fastest just after a step), then refine; each piece is closed form.
    u = np.linspace(0.0, 1.0, samples + 1)
    grid = lo + (hi - lo) * u**2
    e = scenario.reference(grid[1:]) - limit_output(grid[1:], chi, plant, scenario)
    cuts = [lo]
    for k in np.flatnonzero(np.sign(e[:-1]) * np.sign(e[1:]) < 0):
        a, b = grid[k + 1], grid[k + 2]
        cuts.append(brentq(_error, a, b, args=(chi, plant, scenario), xtol=1e-13, rtol=1e-15))
    cuts.append(hi)
    terms = _terms(chi, plant, scenario)
    F = [_antiderivative(c, terms, scenario.r, scenario.t_r, plant.T) for c in cuts]
    return float(sum(abs(b - a) for a, b in zip(F[:-1], F[1:], strict=True)))


def itae_floor(chi: float, plant: Plant = _PAPER_PLANT, scenario: Scenario = PAPER_SCENARIO, *,
               samples: int = 4000) -> FloorResult:
    """ITAE of the limit response as the controller gain grows, with a perfect model.

    The limit output is ``Gp2 r + G (1 - Gp2) d`` (module notes); it does not
    depend on the controller order ``lam``.

    Parameters
    ----------
    chi : float
        Predictor order, in ``(0, plant.n]``.
    plant : Plant
        The plant ``K / (Ts+1)**n``, also the predictor's model. Default the
        paper's ``1 / (20 s + 1)**4``.
    scenario : Scenario
        Default the paper's (unit step at 5 s, load 5 at 500 s, 1000 s).
    samples : int
        Grid points per phase used to bracket the sign changes of the error.

    Returns
    -------
    FloorResult
        ``.itae``, ``.tracking`` and ``.load`` in s^2 times output units.

    Examples
    --------
    >>> f = itae_floor(1.0)
    >>> round(f.itae), round(f.tracking), round(f.load)
    (188699, 2700, 185999)
    """
    chi = _check(chi, plant, scenario)
    if samples < 10:
        raise ValueError(f"samples must be >= 10, got {samples!r}")
    tracking = _abs_integral(scenario.t_r, scenario.t_d, chi, plant, scenario, samples)
    load = _abs_integral(scenario.t_d, scenario.t_end, chi, plant, scenario, samples)
    return FloorResult(chi, tracking + load, tracking, load)


# --------------------------------------------------------------------------- mismatch


def _limit_maps(s: NDArray[np.complex128], chi: float, plant: Plant, model: Plant):
    G = plant_response(s, plant)
    gp1, gp2, _ = predictor_responses(s, chi, model)
    G3 = gp1 - gp1 * gp2
    D = G + G3
    return G / D, G * G3 / D, D


def limit_rhp_zeros(chi: float, plant: Plant = _PAPER_PLANT, model: Plant | None = None, *,
                    points: int = 200_001) -> int:
    """Number of zeros of ``G + G3`` in the open right half plane.

    They are the poles the closed loop tends to as the gain grows; with one
    or more, every high-gain design is unstable. ``G + G3`` is analytic off
    the negative real axis, and so is ``Gp1``, which has no zeros; their
    ratio tends to 1 as ``|s| -> inf`` (for ``chi`` below both orders). By the
    argument principle on the right half plane the count is ``-phi(inf) / pi``,
    ``phi`` the phase of ``(G + G3) / Gp1`` at ``j w``, unwrapped from
    ``w = 0`` (where the ratio is ``K / Km``).

    Raises
    ------
    ValueError
        If ``G + G3`` has a zero on the imaginary axis (to the grid's
        resolution) or the count is not near an integer.
    """
    model = plant if model is None else model
    chi = check_half_open("chi", chi, 0.0, model.n)
    if chi >= min(plant.n, model.n):
        raise ValueError(f"chi must be below both orders for the high-gain limit, got {chi}")
    tmin = min(plant.T, model.T)
    w = np.concatenate([[0.0], np.logspace(-6, 8, points) / tmin])
    s = 1j * w
    ratio = _limit_maps(s, chi, plant, model)[2] / predictor_responses(s, chi, model)[0]
    ratio = ratio * (model.K / plant.K)  # real and positive at w = 0
    if np.min(np.abs(ratio)) < 1e-9:
        raise ValueError("G + G3 vanishes on the imaginary axis: the limit is marginal")
    phi = np.unwrap(np.angle(ratio))
    count = -phi[-1] / np.pi
    if abs(count - round(count)) > 0.05:
        raise ValueError(f"zero count {count:.3f} is not an integer; refine the grid")
    return int(round(count))


def itae_limit(chi: float, plant: Plant = _PAPER_PLANT, model: Plant | None = None,
               scenario: Scenario = PAPER_SCENARIO, *, refine: int = 4) -> FloorResult:
    """ITAE of the high-gain limit for a predictor built on ``model``, by numerical inversion.

    The limit maps ``G / (G + G3)`` and ``G G3 / (G + G3)`` (module notes)
    are inverted as step responses on a grid ``refine`` times finer than the
    scenario's, by the tail-corrected Fourier series, and ``|e| t`` is
    integrated by the trapezoidal rule on each phase. With ``model = plant``
    this reproduces :func:`itae_floor` (a test).

    Parameters
    ----------
    chi : float
        Predictor order, below both ``plant.n`` and ``model.n``.
    plant : Plant
        The real plant.
    model : Plant or None
        The predictor's model; ``None`` means ``plant``.
    scenario : Scenario
    refine : int
        Grid refinement factor, >= 1.

    Returns
    -------
    FloorResult
        With ``stable=False`` and ``inf`` values if ``G + G3`` has a zero in
        the right half plane (:func:`limit_rhp_zeros`).
    """
    model = plant if model is None else model
    _check(chi, model, scenario)
    if not (isinstance(refine, int) and refine >= 1):
        raise ValueError(f"refine must be an integer >= 1, got {refine!r}")
    if limit_rhp_zeros(chi, plant, model):
        inf = float("inf")
        return FloorResult(float(chi), inf, inf, inf, stable=False)
    dt = scenario.dt / refine
    n_out = round(scenario.t_end / dt) + 1
    L = 1 << int(np.ceil(np.log2(2 * n_out)))
    fs = FourierSeries(dt, L)
    s = fs.nodes()
    hr, hd, _ = _limit_maps(s, chi, plant, model)
    step_r, step_d = fs.combine(np.stack([hr / s, hd / s]), n_out)
    step_r[0] = step_d[0] = 0.0  # both maps vanish at s -> inf: the step responses start at 0
    t = np.arange(n_out) * dt
    y = np.zeros(n_out)
    for amp, step, ts in ((scenario.r, step_r, scenario.t_r), (scenario.d, step_d, scenario.t_d)):
        k = round(ts / dt)
        y[k:] += amp * step[: n_out - k]
    f = np.abs(scenario.reference(t) - y) * t
    kr, kd = round(scenario.t_r / dt), round(scenario.t_d / dt)

    def trap(lo: int, hi: int, first: float) -> float:
        g = f[lo : hi + 1].copy()
        g[0] = first  # right limit at the step
        return float(dt * (g.sum() - 0.5 * (g[0] + g[-1])))

    # The error jumps by r at t_r and is continuous at t_d.
    tracking = trap(kr, kd, abs(scenario.r) * scenario.t_r)
    load = trap(kd, n_out - 1, f[kd])
    return FloorResult(float(chi), tracking + load, tracking, load)
