"""PI control with a classical Smith predictor on an FOPDT model, and its stability.

The predictor feeds back ``Gm0 (1 - e^{-theta s}) u`` with
``Gm0 = Km/(tau s + 1)``, the FOPDT model of :mod:`fosp_utils.pi_tuning`:

* :func:`simulate_smith`: a batch of PI (+ predictor) designs on the scenario;
* :func:`smith_stability`: exact stability by the argument principle;
* :func:`smith_objective`: the MO-GA objective over ``(kp, ki)``.

How the Smith-predictor loop is simulated
-----------------------------------------
The dead time makes the loop a delay-differential system, so the exact
simulator of :mod:`fosp_utils.simulate` (Talbot contour for short times) does
not apply: ``e^{-theta s}`` grows without bound on the left half of a Talbot
contour, and the tail correction of the Fourier series assumes a transform
that varies slowly along the Bromwich line, which ``e^{-i theta omega}`` does
not (on a test with a step of a delayed lag the corrected series was off by
1e11, the uncorrected one by 1e-2). Instead the loop is integrated in state
space on the scenario grid:

* plant (integer order ``n``, a cascade of ``n`` exact lags), model lag, and
  the PI integrator form one linear system ``z' = F z + g_r r + g_d d + H v``,
  where ``v(t)`` collects the delayed signals (``x_m(t - theta)``, and the
  plant output ``y(t - theta_p)`` when the plant has a dead time);
* over each grid step ``r`` and ``d`` are constant and ``v`` is the cubic
  through four stored grid values around ``t - theta`` (the delay is a
  multiple of ``dt``, so these are exact grid values); the step is then
  propagated *exactly* for that input by one matrix exponential
  (Van Loan's augmented-matrix form with polynomial input states).

The only approximation is the cubic interpolation of the delayed states,
local error ``O(dt**4)``. The steps of ``r`` and ``d`` put kinks into the
states at ``t_r`` and ``t_d``; there a one-sided stencil is used so that no
cubic spans a kink (a centred one costs ``O(dt**2)`` and was seen at 2e-5).
ITAE and energy are integrated by Simpson's rule on ``[t_r, t_d]`` and
``[t_d, t_end]``. ``tests/baselines_test.py`` checks the output against the
closed form of the delay-free loop (perfect FOPDT model: the output is the
delay-free response shifted by ``theta``; agreement ~1e-11 at ``dt = 1/8`` s)
and, without a predictor, the objectives against the exact simulator
(~1e-12 relative).

Stability of the delay loop is decided by the argument principle on
``Delta(i omega) = 1 + C (G + Gm0 (1 - e^{-i theta omega}))``
(:func:`smith_stability`).

References
----------
O. J. M. Smith, "Closer control of loops with dead time", Chem. Eng. Prog.
53 (1957) 217-219.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from fosp_utils._validate import check_positive, check_real
from fosp_utils.lti import TimeResult
from fosp_utils.models import Plant
from fosp_utils.pi_tuning import FOPDT
from fosp_utils.scenario import PAPER_SCENARIO, Scenario
from fosp_utils.stability import unwrap_phase

__all__ = ["SmithResponse", "simulate_smith", "smith_stability", "smith_objective"]


@dataclass(frozen=True)
class SmithResponse(TimeResult):
    """Responses of a batch of PI (+ classical Smith predictor) designs.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Scenario grid in seconds.
    y, u : ndarray, shape (m, N)
        Plant output and controller output (right-continuous at the steps;
        the plant input is ``u + d``).
    itae : ndarray, shape (m,)
        ``int |r - y| t dt`` over the horizon (s^2).
    energy : ndarray, shape (m,)
        ``int u^2 dt`` over the horizon (s).
    r, d : ndarray, shape (N,)
        Set point and input disturbance on ``t`` (the same for every design).
    """

    t: NDArray[np.float64]
    y: NDArray[np.float64]
    u: NDArray[np.float64]
    itae: NDArray[np.float64]
    energy: NDArray[np.float64]
    r: NDArray[np.float64] | None = None
    d: NDArray[np.float64] | None = None


def _delay_steps(name: str, delay: float, dt: float) -> int:
    k = delay / dt
    if abs(k - round(k)) > 1e-9 * max(1.0, k):
        raise ValueError(f"{name} = {delay} s must be an integer multiple of dt = {dt} s")
    k = round(k)
    if k in (1, 2):
        raise ValueError(f"{name} must be 0 or at least 3 dt (cubic stencil), got {delay}")
    return k


def _integer_order(plant: Plant) -> int:
    n = round(plant.n)
    if abs(plant.n - n) > 1e-12:
        raise ValueError(f"simulate_smith needs an integer plant order, got n = {plant.n!r}")
    return n


def _stencil_matrix(dt: float, first: int) -> NDArray[np.float64]:
    # Rows map samples at offsets first .. first + 3 (units of dt) to the
    # value and first three derivatives at offset 0.
    x = (first + np.arange(4.0)) * dt
    a = np.linalg.inv(np.vander(x, 4, increasing=True))  # samples -> monomial coefficients
    return np.array([1.0, 1.0, 2.0, 6.0])[:, None] * a


def _simpson(f: NDArray[np.float64], dt: float) -> NDArray[np.float64]:
    """Composite Simpson along the last axis; an odd last interval by the trapezoid."""
    m = f.shape[-1] - 1
    if m < 2:
        return dt * 0.5 * (f[..., 0] + f[..., -1]) if m == 1 else np.zeros(f.shape[:-1])
    me = m - (m % 2)
    s = dt / 3.0 * (f[..., 0] + f[..., me] + 4.0 * f[..., 1:me:2].sum(-1)
                    + 2.0 * f[..., 2:me - 1:2].sum(-1))
    if me < m:
        s = s + 0.5 * dt * (f[..., me] + f[..., m])
    return s


def simulate_smith(
    kp: ArrayLike,
    ki: ArrayLike,
    plant: Plant | None = None,
    model: FOPDT | None = None,
    scenario: Scenario = PAPER_SCENARIO,
    plant_delay: float = 0.0,
) -> SmithResponse:
    """Simulate PI control, with or without a classical Smith predictor.

    The loop is ``u = C (r - y - Gm0 u + Gm0 e^{-theta s} u)``,
    ``y = G e^{-theta_p s} (u + d)``, with ``C = kp + ki/s``,
    ``Gm0 = Km/(tau s + 1)`` and ``G = K/(Ts+1)**n``. The integration scheme
    and its accuracy are described in the module docstring.

    Parameters
    ----------
    kp, ki : float or array_like of shape (m,)
        PI gains (``ki`` in 1/s), > 0; arrays simulate a batch.
    plant : Plant, optional
        Real plant with an integer order; default ``1/(20 s + 1)**4``.
    model : FOPDT or None
        The predictor's model; ``None`` means no predictor (plain PI).
        ``model.theta`` must be 0 or a multiple of ``scenario.dt`` of at
        least 3 steps.
    scenario : Scenario
    plant_delay : float
        Dead time of the real plant in seconds (same grid rule); 0 for the
        paper's plant. Used by the tests, where the plant is itself an FOPDT.

    Returns
    -------
    SmithResponse

    Notes
    -----
    The response of an unstable design grows without bound; check
    :func:`smith_stability` first (:func:`smith_objective` does).
    """
    plant = Plant() if plant is None else plant
    if not isinstance(plant, Plant):
        raise ValueError(f"plant must be a fosp_utils.Plant, got {type(plant).__name__}")
    if model is not None and not isinstance(model, FOPDT):
        raise ValueError(f"model must be an FOPDT or None, got {type(model).__name__}")
    kp, ki = _check_gains(kp, ki)
    dt = scenario.dt
    n = _integer_order(plant)
    mp = _delay_steps("plant_delay", check_real("plant_delay", plant_delay), dt)
    mm = 0 if model is None else _delay_steps("model.theta", model.theta, dt)
    loop = _state_space(kp, ki, plant, model, n, mp, mm)
    Z = _march(loop, _step_maps(loop, dt), scenario)
    y, u = _signals(loop, Z, scenario, kp, ki, n, mp, mm)
    itae, energy = _objectives(y, u, scenario)
    t = scenario.time()
    return SmithResponse(t, y, u, itae, energy, scenario.reference(t), scenario.disturbance(t))


def _check_gains(kp: ArrayLike, ki: ArrayLike) -> tuple[NDArray, NDArray]:
    kp = np.atleast_1d(np.asarray(kp, dtype=float))
    ki = np.atleast_1d(np.asarray(ki, dtype=float))
    kp, ki = np.broadcast_arrays(kp, ki)
    if kp.ndim != 1 or not (np.all(kp > 0) and np.all(ki > 0)):
        raise ValueError("kp and ki must be positive scalars or 1-d arrays")
    if not (np.all(np.isfinite(kp)) and np.all(np.isfinite(ki))):
        raise ValueError("kp and ki must be finite")
    return kp, ki


@dataclass(frozen=True)
class _Loop:
    """The loop ``z' = F z + g_r r + g_d d + H v`` for a batch of ``m`` designs.

    ``z`` = (plant lags x_1..x_n, model lag x_m, PI integral x_i); ``v`` the
    delayed signals, each listed in ``delayed`` as (state index, delay steps,
    sign in the error).
    """

    F: NDArray      # (m, nz, nz)
    g_r: NDArray    # (m, nz)
    g_d: NDArray    # (m, nz)
    H: NDArray      # (m, nz, nv)
    delayed: list
    has_model: bool


def _state_space(kp, ki, plant: Plant, model: FOPDT | None, n: int, mp: int, mm: int) -> _Loop:
    nz = n + 2
    im, ii = n, n + 1
    m = kp.size
    has_m = model is not None
    # e' = r - yfb - x_m + v_m, expressed as coefficients on z, r, and v.
    e_z = np.zeros(nz)
    if mp == 0:
        e_z[n - 1] = -1.0
    if has_m:
        e_z[im] = -1.0
    delayed = []                       # (state index, delay steps, sign in e')
    if mp > 0:
        delayed.append((n - 1, mp, -1.0))
    if has_m and mm > 0:
        delayed.append((im, mm, +1.0))
    nv = len(delayed)
    e_v = np.array([sgn for _, _, sgn in delayed])

    # u = kp e' + ki x_i; build F (m, nz, nz), g_r, g_d, H (m, nz, nv) per design.
    F = np.zeros((m, nz, nz))
    u_z = kp[:, None] * e_z[None, :]
    u_z[:, ii] += ki
    u_r = kp
    u_v = kp[:, None] * e_v[None, :]
    g_r = np.zeros((m, nz))
    g_d = np.zeros((m, nz))
    H = np.zeros((m, nz, nv))
    T, K = plant.T, plant.K
    F[:, 0, :] = K * u_z / T
    F[:, 0, 0] -= 1.0 / T
    g_r[:, 0] = K * u_r / T
    g_d[:, 0] = K / T
    H[:, 0, :] = K * u_v / T
    for k in range(1, n):
        F[:, k, k] = -1.0 / T
        F[:, k, k - 1] = 1.0 / T
    if has_m:
        F[:, im, :] = model.K * u_z / model.tau
        F[:, im, im] -= 1.0 / model.tau
        g_r[:, im] = model.K * u_r / model.tau
        H[:, im, :] = model.K * u_v / model.tau
    F[:, ii, :] = e_z
    g_r[:, ii] = 1.0
    H[:, ii, :] = e_v
    return _Loop(F, g_r, g_d, H, delayed, has_m)


def _step_maps(loop: _Loop, dt: float) -> tuple:
    """Exact one-step maps ``(Phi, Gr, Gd, Gv)``: r, d constant and v cubic over a step."""
    m, nz, _ = loop.F.shape
    nv = len(loop.delayed)
    # Augmented generator: z, r, d, then (v, v', v'', v''') of each delayed signal.
    na = nz + 2 + 4 * nv
    M = np.zeros((m, na, na))
    M[:, :nz, :nz] = loop.F
    M[:, :nz, nz] = loop.g_r
    M[:, :nz, nz + 1] = loop.g_d
    for q in range(nv):
        b = nz + 2 + 4 * q
        M[:, :nz, b] = loop.H[:, :, q]
        for o in range(3):
            M[:, b + o, b + o + 1] = 1.0
    E = scipy.linalg.expm(M * dt)
    Phi = E[:, :nz, :nz]
    Gr = E[:, :nz, nz]
    Gd = E[:, :nz, nz + 1]
    Gv = [E[:, :nz, nz + 2 + 4 * q: nz + 6 + 4 * q] for q in range(nv)]  # (m, nz, 4)
    return Phi, Gr, Gd, Gv


def _march(loop: _Loop, maps: tuple, scenario: Scenario) -> NDArray[np.float64]:
    """States on the grid, shape (N, m, nz); delayed inputs from stored samples."""
    Phi, Gr, Gd, Gv = maps
    m, nz, _ = loop.F.shape
    dt = scenario.dt
    # Centred stencil (-1 .. 2); one-sided ones where a step of r or d leaves a
    # kink at either end of the interpolated interval, so that the cubic never
    # spans a kink (it would cost O(dt**2) there instead of O(dt**4)).
    stencils = {f: _stencil_matrix(dt, f) for f in (-1, 0, -2)}
    kinks = {round(scenario.t_r / dt), round(scenario.t_d / dt)}

    t = scenario.time()
    N = t.size
    r = scenario.reference(t)
    d = scenario.disturbance(t)
    Z = np.zeros((N + 2, m, nz))       # two leading rows of rest (index shift 2)
    for j in range(N - 1):
        z = Z[j + 2]
        nxt = np.einsum("mab,mb->ma", Phi, z) + Gr * r[j] + Gd * d[j]
        for q, (idx, steps, _) in enumerate(loop.delayed):
            b = j - steps               # interval [b, b + 1] holds t - theta
            first = 0 if b in kinks else -2 if b + 1 in kinks else -1
            rows = np.arange(b + first, b + first + 4) + 2
            samp = np.where(rows[:, None] >= 2, Z[np.maximum(rows, 0), :, idx], 0.0)  # (4, m)
            coef = stencils[first] @ samp   # (4, m): value and derivatives at t_j - theta
            nxt = nxt + np.einsum("mak,km->ma", Gv[q], coef)
        Z[j + 3] = nxt
    return Z[2:]


def _signals(loop: _Loop, Z: NDArray, scenario: Scenario, kp, ki, n: int, mp: int, mm: int):
    """Plant output ``y`` and controller output ``u``, shape (m, N)."""
    N, m, _ = Z.shape
    im, ii = n, n + 1
    r = scenario.reference(scenario.time())

    def lagged(idx: int, steps: int) -> NDArray[np.float64]:
        out = np.zeros((m, N))
        out[:, steps:] = Z[: N - steps, :, idx].T
        return out

    y = lagged(n - 1, mp)
    e = r[None, :] - y
    if loop.has_model:
        e = e - Z[:, :, im].T + lagged(im, mm)
    u = kp[:, None] * e + ki[:, None] * Z[:, :, ii].T
    return y, u


def _objectives(y: NDArray, u: NDArray, scenario: Scenario) -> tuple[NDArray, NDArray]:
    """ITAE and energy by Simpson's rule on the smooth pieces [t_r, t_d] and [t_d, t_end]."""
    dt = scenario.dt
    t = scenario.time()
    N = t.size
    r = scenario.reference(t)
    m = y.shape[0]
    ir, idd = round(scenario.t_r / dt), round(scenario.t_d / dt)
    itae_f = np.abs(r[None, :] - y) * t[None, :]
    en_f = u * u
    itae = np.zeros(m)                 # r = y = u = 0 before the set-point step
    energy = np.zeros(m)
    for lo, hi in ((ir, idd), (idd, N - 1)):
        itae = itae + _simpson(itae_f[:, lo: hi + 1], dt)
        energy = energy + _simpson(en_f[:, lo: hi + 1], dt)
    return itae, energy


def smith_stability(
    kp: float, ki: float, plant: Plant | None = None, model: FOPDT | None = None,
) -> tuple[bool, int]:
    """Closed-loop stability of PI (+ classical Smith predictor) on ``K/(Ts+1)**n``.

    Counts the right-half-plane zeros of
    ``Delta(s) = 1 + C(s) H(s)``, ``C = kp + ki/s``,
    ``H = G + Gm0 (1 - e^{-theta s})``, by the argument principle, for either
    sign of the plant gain ``K`` (with ``K < 0`` and positive PI gains the
    feedback is positive, so the loop is unstable). ``Delta`` is a retarded
    quasi-polynomial ratio, so it has finitely many zeros in ``Re s > 0``.

    The phase of ``Delta(i omega)`` is unwrapped by
    :func:`fosp_utils.stability.unwrap_phase` (adaptive bisection driven by
    the closed-form phase rate) on a band ``[eps, Omega]`` whose ends are set
    by bounds that hold on the whole closed right half plane, with
    ``|T s + 1| >= T |s|``, ``|T s + 1| >= 1`` and ``|e^{-theta s}| <= 1``:

    * beyond ``Omega``: ``|C H| <= (kp + ki/|s|) (|K| (T|s|)**-n
      + 2 |Km| / (tau |s|)) <= 0.1``, so ``Delta`` has no zero there and its
      phase on the big arc ends at the principal ``Arg Delta(i Omega)``;
    * below ``eps``: ``|s Delta / (ki K) - 1| <= 1/4``, bounded with
      ``|H/K - 1| <= mu |s|``, ``mu = n T + |Km| theta / |K|``, so
      ``Delta = (ki K / s)(1 + eta)`` with ``|eta| <= 1/4``: no zero, and
      the small quarter circle turns the phase by ``arg(ki K) - arg
      Delta(i eps)`` on the branch within ``asin(1/4)`` of ``arg(ki K) - pi/2``.

    Parameters
    ----------
    kp, ki : float
        PI gains, > 0 (``ki`` in 1/s).
    plant : Plant, optional
        Default ``1/(20 s + 1)**4`` (any real order is allowed here).
    model : FOPDT or None
        Predictor model; ``None`` means no predictor.

    Returns
    -------
    (stable, rhp_zeros) : (bool, int)
        ``stable`` is also False when the unwrapping cannot resolve the phase
        (a zero on, or numerically on, the imaginary axis).
    """
    plant = Plant() if plant is None else plant
    kp = check_positive("kp", kp)
    ki = check_positive("ki", ki)
    K, T, n = plant.K, plant.T, plant.n

    def fun(s: NDArray) -> tuple[NDArray, NDArray]:
        # Delta and s Delta'/Delta in closed form
        c, s_dc = kp + ki / s, -ki / s
        ts = T * s
        g = K * np.exp(-n * np.log1p(ts))
        s_dg = -n * ts / (1.0 + ts) * g
        if model is None:
            h, s_dh = g, s_dg
        else:
            g0 = model.K / (model.tau * s + 1.0)
            e = np.exp(-model.theta * s)
            h = g + g0 * -np.expm1(-model.theta * s)
            s_dh = s_dg - model.tau * s / (model.tau * s + 1.0) * g0 * (1.0 - e) \
                + g0 * model.theta * s * e
        delta = 1.0 + c * h
        return delta, (s_dc * h + c * s_dh) / delta

    km = 0.0 if model is None else abs(model.K)
    top = 1.0 / T
    while (kp + ki / top) * (abs(K) * (T * top) ** -n
                             + (2.0 * km / (model.tau * top) if model is not None else 0.0)) > 0.1:
        top *= 2.0
    mu = n * T + (km * model.theta / abs(K) if model is not None else 0.0)
    eps = min(ki / kp, 1.0 / T) if model is None else min(ki / kp, 1.0 / T, 1.0 / model.tau)

    def eta(r: float) -> float:
        return kp / ki * r * (1.0 + mu * r) + mu * r + r / (ki * abs(K))

    while eta(eps) > 0.25:
        eps /= 2.0
    r = unwrap_phase(fun, eps, max(top, 10.0 * eps))
    arg_c = 0.0 if K > 0 else np.pi
    centre = arg_c - np.pi / 2
    a_eps = centre + float(_wrap_angle(r.phase[0] - centre))
    z = (float(np.angle(r.delta[-1])) - (a_eps + r.phase[-1] - r.phase[0]) + arg_c) / np.pi
    zi = int(round(z))
    # an unresolved interval is a zero on (or numerically on) the axis: not stable
    return zi == 0 and r.converged and abs(z - zi) < 1e-6, zi


def _wrap_angle(a: float) -> float:
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def smith_objective(
    plant: Plant | None = None, model: FOPDT | None = None,
    scenario: Scenario = PAPER_SCENARIO,
) -> Callable[[NDArray[np.float64]], NDArray[np.float64]]:
    """Batch objective ``X (m, 2) = (kp, ki) -> (ITAE, energy)`` for :func:`fosp_utils.moga.run`.

    Unstable designs (:func:`smith_stability`) score ``(inf, inf)``.
    """
    plant = Plant() if plant is None else plant

    def f(X: NDArray[np.float64]) -> NDArray[np.float64]:
        X = np.asarray(X, dtype=float)
        out = np.full((X.shape[0], 2), np.inf)
        ok = np.array([smith_stability(kp, ki, plant, model)[0] for kp, ki in X])
        if np.any(ok):
            res = simulate_smith(X[ok, 0], X[ok, 1], plant, model, scenario)
            out[ok, 0] = res.itae
            out[ok, 1] = res.energy
        return out

    return f
