"""Identification of ``K e^{-L s} / (T s + 1)**n`` from one step test.

The model of the paper's class, with a real order ``n > 0`` and an optional
dead time ``L >= 0``, has the exact step response

    y(t) = y0 + K A P(n, (t - t0 - L) / T)    for t >= t0 + L, else y0,

where ``A`` is the input step's amplitude applied at ``t0`` and ``P`` is the
regularised lower incomplete gamma function (:func:`scipy.special.gammainc`):
the unit step response of ``(T s + 1)**-n`` is the distribution function of a
gamma law with shape ``n`` and scale ``T``. :func:`identify` fits ``y0, K, T,
n, L`` to the samples by least squares on this exact response; no rational
approximation is involved.

Step detection
--------------
``u`` must hold one step, possibly with noise: the split index maximising the
two-sample contrast ``|mean(u[k:]) - mean(u[:k])| sqrt(k (N - k))`` is the
step, ``A`` is the difference of the means of ``u`` on either side (its
standard error from the scatter of ``u`` is added to ``K_se``), and
``t0`` is the time of the first sample at the new level (the logger is assumed
to record the input it applies). If the two-level model leaves an RMS misfit
of ``u`` above 10 % of ``|A|`` (a ramp, several steps), the data are rejected.
The plant is assumed at rest before ``t0``.

Starting values
---------------
The normalised response ``s(t) = (y - y0) / (y_end - y0)`` of a gamma law has
mean residence time ``tau = n T + L`` and variance ``sigma**2 = n T**2``
(method of moments; ``y0`` from the samples before the step or the first
sample, ``y_end`` from the last 10 % of the record). Two moments cannot
separate ``L`` from ``n T``, so the fit is started from several splits ``L =
f tau`` with ``f`` in {0, 0.15, 0.3, 0.45} (only ``f = 0`` with ``delay=False``)
and the best converged fit is kept. This is robust to noise, to a record
that ends before the response has fully settled, and to the strong
correlation of ``n``, ``T`` and ``L``.

Uncertainty
-----------
Standard errors come from the Jacobian ``J`` at the optimum:
``cov = s**2 (J' J)**-1`` with ``s**2 = SSR / (N - p)``. They are honest for
white measurement noise (the tests check them by Monte Carlo); coloured noise
or a model-structure error makes them too small. ``n``, ``T`` and ``L`` are
strongly correlated: a higher order with a shorter time constant and a
shorter dead time gives almost the same response, so the correlation matrix
is returned as well (``corr``). For ``2 e^{-8 s}/(12 s + 1)**3.6`` sampled
every 0.5 s for 300 s they are ``corr(T, n) = -0.98``, ``corr(n, L) = -0.98``
and ``corr(T, L) = +0.93``: the marginal standard error of one of them is
several times what it would be with the others known. A Monte Carlo of 120
noise draws in the tests reproduces both the spread (within 7 % of the
reported standard errors) and these correlations.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["Identification", "identify", "step_response", "MIN_ROWS"]

#: Fewer rows than this cannot support a 5-parameter fit with a useful residual.
MIN_ROWS = 10
#: Parameter order in the fit, the Jacobian and ``corr``.
PARAMS = ("y0", "K", "T", "n", "L")
#: Bounds of n during the fit; a fit that ends on one has not converged.
_N_BOUNDS = (1e-3, 200.0)


@dataclass(frozen=True)
class Identification:
    """Result of :func:`identify`; ``as_dict()`` is the CLI's JSON object.

    Attributes
    ----------
    K : float
        Static gain, output units per input unit.
    T : float
        Time constant in seconds.
    n : float
        Real order.
    L : float
        Dead time in seconds (0 when ``delay=False``).
    K_se, T_se, n_se, L_se : float
        Standard errors (``L_se`` is 0 when ``delay=False``).
    rms : float
        Root-mean-square residual of ``y``, output units.
    y0 : float
        Output level before the step.
    u_step : float
        Input step amplitude ``A``.
    t0 : float
        Step time in seconds.
    corr : dict
        Correlation coefficients of the estimates, keys like ``"n,T"``.
    n_rows : int
        Samples used.
    nfev : int
        Model evaluations of the winning fit.
    """

    K: float
    T: float
    n: float
    L: float
    K_se: float
    T_se: float
    n_se: float
    L_se: float
    rms: float
    y0: float
    u_step: float
    t0: float
    corr: dict
    n_rows: int
    nfev: int

    def as_dict(self) -> dict:
        """Plain dict of every field (JSON-serialisable)."""
        return asdict(self)


def step_response(t: ArrayLike, K: float, T: float, n: float, L: float = 0.0,
                  t0: float = 0.0, A: float = 1.0, y0: float = 0.0) -> NDArray[np.float64]:
    """Exact response of ``K e^{-L s}/(T s + 1)**n`` to a step ``A`` at ``t0``, plus ``y0``."""
    import scipy.special  # scipy on first use: see the package docstring

    x = np.maximum(np.asarray(t, dtype=float) - t0 - L, 0.0) / T
    return y0 + K * A * scipy.special.gammainc(n, x)


def _as_vector(name: str, v: ArrayLike) -> NDArray[np.float64]:
    try:
        a = np.asarray(v, dtype=float)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{name} must be a 1-D array of numbers") from e
    if a.ndim != 1:
        raise ValueError(f"{name} must be a 1-D array, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        i = int(np.flatnonzero(~np.isfinite(a))[0])
        raise ValueError(f"{name} contains NaN or inf (first at row {i})")
    return a


def _find_step(u: NDArray) -> tuple[int, float, float]:
    N = u.size
    if np.ptp(u) == 0.0:
        raise ValueError("u is flat: the input never changes, so there is no step to identify from")
    c = np.cumsum(u)
    k = np.arange(1, N)
    left = c[:-1] / k
    right = (c[-1] - c[:-1]) / (N - k)
    score = np.abs(right - left) * np.sqrt(k * (N - k))
    j = int(k[np.argmax(score)])
    A = float(np.mean(u[j:]) - np.mean(u[:j]))
    fitted = np.where(np.arange(N) < j, np.mean(u[:j]), np.mean(u[j:]))
    misfit = float(np.sqrt(np.mean((u - fitted) ** 2)))
    if A == 0.0 or misfit > 0.1 * abs(A):
        raise ValueError(
            "u holds no single step: a two-level step leaves an RMS misfit of "
            f"{misfit:.3g} against a step of {A:.3g} (allowed: 10 % of the step)"
        )
    if N - j < MIN_ROWS // 2:
        raise ValueError(f"no step: the input changes only {N - j} rows before the end of the "
                         f"record (need at least {MIN_ROWS // 2} rows after the step)")
    # Noise on the recorded u makes A uncertain, and K = (K A)/A inherits it.
    sigma_u = float(np.sqrt(np.sum((u - fitted) ** 2) / max(N - 2, 1)))
    return j, A, sigma_u * math.sqrt(1.0 / j + 1.0 / (N - j))


def _moments(tt: NDArray, s: NDArray) -> tuple[float, float]:
    """Mean and variance of the distribution whose CDF samples are ``s(tt)``, tt from 0."""
    tail = np.clip(1.0 - s, 0.0, None)
    m1 = float(np.trapezoid(tail, tt))
    m2 = float(np.trapezoid(2.0 * tt * tail, tt))
    return m1, max(m2 - m1 * m1, 1e-12 * max(m1, 1e-300) ** 2)


def identify(t: ArrayLike, u: ArrayLike, y: ArrayLike, delay: bool = True,
             max_nfev: int = 2000) -> Identification:
    """Fit ``K e^{-L s}/(T s + 1)**n`` to one step test.

    Parameters
    ----------
    t : array_like
        Sample times in seconds, strictly increasing (any spacing).
    u : array_like
        Plant input: one step of any amplitude at any time, possibly noisy.
    y : array_like
        Plant output, possibly noisy; the plant is at rest before the step.
    delay : bool
        Fit a dead time ``L >= 0``; ``False`` fixes ``L = 0``.
    max_nfev : int
        Model evaluations allowed per start of the least-squares fit.

    Returns
    -------
    Identification
        ``K, T, n, L``, their standard errors, the residual RMS and the
        correlations; see the module docstring for the method.

    Raises
    ------
    ValueError
        Arrays of different lengths, fewer than :data:`MIN_ROWS` rows, a
        non-increasing ``t``, NaN or inf, a flat ``u``, no single step in
        ``u``, or a fit that does not converge (no response in ``y``,
        parameters not identifiable).

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(0.0, 400.0, 1.0)
    >>> u = np.where(t >= 10.0, 2.0, 0.0)
    >>> y = step_response(t, K=1.5, T=20.0, n=3.5, L=5.0, t0=10.0, A=2.0)
    >>> r = identify(t, u, y)
    >>> [round(v, 6) for v in (r.K, r.T, r.n, r.L)]
    [1.5, 20.0, 3.5, 5.0]
    """
    t, u, y = _check_rows(t, u, y)
    j, A, A_se = _find_step(u)
    t0 = float(t[j])
    t_span = float(t[-1] - t0)
    lo = np.array([-np.inf, -np.inf, 1e-6 * t_span, _N_BOUNDS[0], 0.0])
    hi = np.array([np.inf, np.inf, 1e3 * t_span, _N_BOUNDS[1], t_span])
    import scipy.optimize

    model = _StepModel(t, y, t0, A, delay)
    best = None
    for p0 in _starting_values(t, y, j, A, delay, lo, hi):
        m = p0.size
        res = scipy.optimize.least_squares(
            model.residual, p0, jac=model.jacobian, bounds=(lo[:m], hi[:m]), x_scale="jac",
            max_nfev=max_nfev, xtol=1e-12, ftol=1e-12, gtol=1e-12, method="trf",
        )
        if res.status > 0 and np.isfinite(res.cost) and (best is None or res.cost < best.cost):
            best = res
    if best is None:
        raise ValueError(f"the fit did not converge within max_nfev = {max_nfev} evaluations "
                         "from any starting value")
    p = best.x
    n_hat = float(p[3])
    if n_hat <= 1.001 * _N_BOUNDS[0] or n_hat >= 0.999 * _N_BOUNDS[1]:
        raise ValueError(f"the fit did not converge: the order n ran to its bound ({n_hat:.3g})")
    r, cov = _residual_and_covariance(model, p)
    se = np.sqrt(np.diag(cov))
    names = PARAMS[: p.size]
    corr = {}
    for a in range(1, p.size):
        for b in range(a + 1, p.size):
            corr[f"{names[a]},{names[b]}"] = float(cov[a, b] / (se[a] * se[b]))
    y0, K, T, n, L = model.unpack(p)
    se[1] = math.hypot(se[1], K * A_se / A)
    if abs(K) < 2.0 * se[1]:
        raise ValueError(f"the fit did not converge: the gain K = {K:.3g} is not distinguishable "
                         f"from 0 (se {se[1]:.3g}); y shows no clear response to the step")
    return Identification(
        K=float(K), T=float(T), n=float(n), L=float(L),
        K_se=float(se[1]), T_se=float(se[2]), n_se=float(se[3]),
        L_se=float(se[4]) if delay else 0.0,
        rms=float(math.sqrt(float(r @ r) / t.size)), y0=float(y0), u_step=A, t0=t0,
        corr=corr, n_rows=int(t.size), nfev=int(best.nfev),
    )


def _check_rows(t: ArrayLike, u: ArrayLike, y: ArrayLike) -> tuple[NDArray, NDArray, NDArray]:
    t = _as_vector("t", t)
    u = _as_vector("u", u)
    y = _as_vector("y", y)
    if not (t.size == u.size == y.size):
        raise ValueError(f"t, u and y must have the same length, got {t.size}, {u.size}, {y.size}")
    if t.size < MIN_ROWS:
        raise ValueError(f"too few rows: {t.size} (need at least {MIN_ROWS})")
    dtv = np.diff(t)
    if np.any(dtv <= 0):
        i = int(np.flatnonzero(dtv <= 0)[0]) + 1
        raise ValueError(f"t must be strictly increasing; it is not at row {i} (t = {t[i]!r})")
    return t, u, y


def _starting_values(t: NDArray, y: NDArray, j: int, A: float, delay: bool,
                     lo: NDArray, hi: NDArray) -> list[NDArray]:
    """Moment-based starts ``(y0, K, T, n[, L])``, one per trial dead-time fraction."""
    t0 = float(t[j])
    y0_0 = float(np.mean(y[:j])) if j >= 1 else float(y[0])
    tail = max(3, (t.size - j) // 10)
    dy = float(np.mean(y[-tail:])) - y0_0
    tt = t[j:] - t0
    if dy == 0.0:
        raise ValueError("the fit did not converge: y shows no response to the step")
    tau, var = _moments(tt, (y[j:] - y0_0) / dy)
    tau = max(tau, 1e-3 * tt[-1])
    K0 = dy / A
    t_span = float(t[-1] - t0)
    m = 5 if delay else 4
    starts = []
    for f in (0.0, 0.15, 0.3, 0.45) if delay else (0.0,):
        L0 = f * tau
        n0 = float(np.clip((tau - L0) ** 2 / var, 0.3, 50.0))
        T0 = float(max((tau - L0) / n0, 1e-3 * t_span))
        # Moments of noise-dominated data can fall outside the box; start inside it.
        starts.append(np.clip(np.array([y0_0, K0, T0, n0, min(L0, 0.9 * t_span)][:m]),
                              lo[:m] * (1 + 1e-9), hi[:m] * (1 - 1e-9)))
    return starts


class _StepModel:
    """Scaled residual of the gamma-law step response and its analytic Jacobian."""

    def __init__(self, t: NDArray, y: NDArray, t0: float, A: float, delay: bool) -> None:
        self.t, self.y, self.t0, self.A, self.delay = t, y, t0, A, delay
        self.scale_y = max(float(np.ptp(y)), 1e-300)

    def unpack(self, p: NDArray) -> tuple[float, float, float, float, float]:
        return (p[0], p[1], p[2], p[3], p[4] if self.delay else 0.0)

    def residual(self, p: NDArray) -> NDArray:
        y0, K, T, n, L = self.unpack(p)
        return (step_response(self.t, K, T, n, L, self.t0, self.A, y0) - self.y) / self.scale_y

    def jacobian(self, p: NDArray) -> NDArray:
        import scipy.special

        y0, K, T, n, L = self.unpack(p)
        t, A = self.t, self.A
        x = np.maximum(t - self.t0 - L, 0.0) / T
        P = scipy.special.gammainc(n, x)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            dens = np.where(x > 0, np.exp((n - 1) * np.log(np.where(x > 0, x, 1.0)) - x
                                          - scipy.special.gammaln(n)), 0.0)
        h = 1e-6 * max(n, 1e-3)
        dPdn = (scipy.special.gammainc(n + h, x) - scipy.special.gammainc(n - h, x)) / (2 * h)
        cols = [np.ones_like(t), A * P, -K * A * dens * x / T, K * A * dPdn]
        if self.delay:
            cols.append(-K * A * dens / T)
        return np.column_stack(cols) / self.scale_y


def _residual_and_covariance(model: _StepModel, p: NDArray) -> tuple[NDArray, NDArray]:
    """Unscaled residual at ``p`` and the parameters' covariance ``s^2 (J^T J)^-1``."""
    J = model.jacobian(p) * model.scale_y
    r = model.residual(p) * model.scale_y
    dof = model.t.size - p.size
    s2 = float(r @ r) / dof
    jtj = J.T @ J
    try:
        cov = s2 * np.linalg.inv(jtj)
    except np.linalg.LinAlgError:
        cov = None
    if cov is None or not np.all(np.isfinite(cov)) or np.any(np.diag(cov) < 0) \
            or np.linalg.cond(jtj) > 1e14:
        raise ValueError("the fit did not converge: the parameters are not identifiable from "
                         "these data (singular Jacobian; is there a response in y?)")
    return r, cov
