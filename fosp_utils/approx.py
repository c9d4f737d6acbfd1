"""Rational (integer-order) approximations of the fractional blocks.

The paper implements ``Gc = (kp + ki/s)**lam`` and ``Gp1 = Km/(Tm s+1)**chi``
"by the approximate method of frequency domain response" and simulates the
result in Simulink. This module is that route: every fractional block becomes a
stable, proper python-control :class:`~control.StateSpace` object.

Structure
---------
Three rules shape it: split off the integer part of every order (the
Oustaloup family is derived for orders below 1), keep the integrator exact
(an approximated fractional integrator has a finite DC gain and leaves an
offset under load), and make the DC gain of ``Gp1`` exact (a 1 % error
leaves an offset of about 0.04 after the load of 5, adding about 1.6e4 to
ITAE).

Every fractional block is reduced to one *core factor* ``(1 + x)**gamma`` with
``|gamma| < 1``, times exact integer-order parts:

* lag ``gain/(T s + 1)**order`` = ``gain/(T s+1)**m * (1 + x)**-f`` with
  ``x = T s``, ``m = floor(order)`` exact and ``f = order - m``;
* controller ``(kp + ki/s)**lam = kp**lam * (s + a)/s * (1 + x)**(lam - 1)`` with
  ``a = ki/kp`` and ``x = a/s``. The integrator ``(s + a)/s`` is exact, so the
  loop keeps integral action, and hence zero offset under a load step, for
  every ``lam`` in (0, 2) and every method.

The core approximation is written in normalised factors
``prod (1 + x/z_k)/(1 + x/p_k)`` with ``z_k, p_k > 0``: it equals 1 at
``x = 0`` exactly and all its poles are real and negative. Substituting
``x = T s`` gives a lag with the exact DC gain ``gain``; substituting
``x = a/s`` gives a controller factor that is exactly 1 at ``s = inf`` and maps
every pole and zero onto the branch cut ``[-a, 0]`` of ``(1 + a/s)**gamma``.
So every result is stable and proper by construction, and no polynomial
coefficients are ever formed: blocks are built as cascades of first-order
sections in state space.

Methods (registry :data:`METHODS`)
----------------------------------
``"fit"`` (default)
    Nonlinear least squares on ``log`` of the response, i.e. relative
    magnitude and phase error in radians, over log-spaced points of the band,
    with the log-locations of poles and zeros as parameters (so they stay on
    the negative real axis), started from an Oustaloup-type interlacing.
    ``order`` is the number of pole-zero pairs per decade of the non-trivial
    part of the band.
``"oustaloup"``
    Oustaloup's recursive filter (Oustaloup et al. 2000; FOMCON ``oustafod``)
    for ``sigma**gamma`` on the band, applied to ``sigma = 1 + x``; ``order``
    is FOMCON's ``N`` (``2N + 1`` pole-zero pairs).
``"refined_oustaloup"``
    Xue's modified filter with ``b = 10``, ``d = 9`` (FOMCON ``new_fod``):
    ``N`` pairs times a quadratic correction, applied as above. For negative
    ``gamma`` the reciprocal of the filter of ``-gamma`` is used, because the
    published quadratic has a right-half-plane pole when ``gamma < 0``. Its
    constant gain ``(d/b)**gamma`` is immaterial here: the normalisation at
    ``x = 0`` removes it.

Defaults and measured accuracy
------------------------------
``ApproxSettings()`` is ``method="fit"``, ``wb = 1e-5`` rad/s,
``wh = 1e3`` rad/s, ``order = 2`` pairs per decade (about 14 pairs per
fractional factor, ~32 states in the closed loop). On 11 designs with
``lam, chi`` spanning (0, 2) on ``1/(20 s + 1)**4`` in the paper's scenario,
ITAE and control energy agreed with the exact simulator
(:func:`fosp_utils.simulate.evaluate`) to better than 0.005 % (target: 1 % and
2 %); ``tests/approx_sim_test.py`` holds four of them to the target. Why these
values:

* ``wb``: ITAE feels the controller below ``1/t_end`` because the tracking
  error decays like ``t**-lam``. Because the integrator is exact and only the
  bounded factor ``(1 + a/s)**(lam-1)`` is approximated, the sensitivity to
  ``wb`` is small here: ``wb = 1e-4`` and ``1e-3`` changed ITAE by < 0.01 % on
  the same designs. Without that split, with the whole ``(kp + ki/s)**lam``
  approximated on a band, ``wb = 1e-4`` and ``1e-3`` changed ITAE by
  -0.3 % / -2.4 % on a test loop.
  ``1e-5`` costs the fit only a few pairs.
* ``wh``: 1e3 rad/s resolves the fast layer of ``u`` after the set-point step
  (``u`` falls from ``kp**lam`` like ``t**-chi``) down to about a millisecond.
* ``order = 2``: the log-response error of a factor is ~1e-4; one pair per
  decade leaves ~1e-2.

For comparison (same designs): ``"oustaloup"`` with ``N = 5`` on
``[1e-5, 1e3]`` was within 0.07 % (ITAE) and 0.12 % (energy);
``"refined_oustaloup"`` within 3.4 % and 4.7 %; FOMCON's defaults
(``"oustaloup"``, ``N = 5``, ``[1e-3, 1e3]``) within 3.8 % and 7.6 %.

References
----------
A. Oustaloup, F. Levron, B. Mathieu, F. M. Nanot, "Frequency-band complex
noninteger differentiator: characterization and synthesis", IEEE Trans.
Circuits Syst. I 47(1), 25-39, 2000.
D. Xue, C. Zhao, Y. Q. Chen, "A modified approximation method of fractional
order system", Proc. IEEE ICMA, 2006.
A. Tepljakov, FOMCON toolbox for MATLAB (``oustapp``, ``new_fod``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from fosp_utils._validate import (
    check_choice,
    check_int,
    check_open_interval,
    check_positive,
    check_real,
)
from fosp_utils.models import LAMBDA_RANGE

# python-control, with the matplotlib and scipy.signal it imports, is most of
# the cost of importing this package, and the exact engine never needs it: the
# functions that build state-space objects import it themselves.
if TYPE_CHECKING:
    import control

__all__ = [
    "ApproxSettings",
    "CoreFactor",
    "METHODS",
    "DEFAULT_ORDERS",
    "approx_core",
    "approx_fopi",
    "approx_lag",
    "approx_fractional_power",
    "zpk_ss",
]

#: Below this dimensionless frequency ``(1 + j nu)**gamma`` is ``1 + j gamma nu``
#: to 1e-4; the fit spends its pairs above it.
_NU_TRIVIAL = 1e-2
#: Log-spaced fit points per decade; 6x the default pole density.
_FIT_POINTS_PER_DECADE = 12


@dataclass(frozen=True)
class CoreFactor:
    """Rational approximation ``prod (1 + x/z_k) / (1 + x/p_k)`` of ``(1 + x)**gamma``.

    ``zeros`` and ``poles`` hold the positive numbers ``z_k``, ``p_k``: the
    roots lie at ``x = -z_k`` and ``x = -p_k``. The value at ``x = 0`` is 1.
    """

    zeros: tuple[float, ...]
    poles: tuple[float, ...]

    def response(self, x: NDArray[np.complex128]) -> NDArray[np.complex128]:
        """Evaluate the factor at complex ``x``."""
        x = np.asarray(x, dtype=np.complex128)[..., None]
        z = np.asarray(self.zeros)
        p = np.asarray(self.poles)
        return np.prod((1.0 + x / z), axis=-1) / np.prod((1.0 + x / p), axis=-1)


@dataclass(frozen=True)
class ApproxSettings:
    """How fractional blocks are turned into rational ones.

    Parameters
    ----------
    method : str
        A key of :data:`METHODS`: ``"fit"``, ``"oustaloup"`` or
        ``"refined_oustaloup"``.
    wb, wh : float
        Approximation band in rad/s, ``0 < wb < wh``. Defaults 1e-5 and 1e3;
        see the module docstring for why.
    order : int or None
        Method-specific order (pairs per decade for ``"fit"``, FOMCON's ``N``
        for the Oustaloup filters); ``None`` takes :data:`DEFAULT_ORDERS`.
    """

    method: str = "fit"
    wb: float = 1e-5
    wh: float = 1e3
    order: int | None = None

    def __post_init__(self) -> None:
        check_choice("method", self.method, tuple(sorted(METHODS)))
        wb = check_positive("wb", self.wb)
        wh = check_positive("wh", self.wh)
        if not wh > wb:
            raise ValueError(f"wh must be > wb = {wb} (allowed range (wb, inf)), got {wh!r}")
        order = DEFAULT_ORDERS[self.method] if self.order is None else self.order
        order = check_int("order", order, 1)
        object.__setattr__(self, "wb", wb)
        object.__setattr__(self, "wh", wh)
        object.__setattr__(self, "order", int(order))


# --------------------------------------------------------------------------
# Approximations of sigma**gamma (Oustaloup family) and of (1 + x)**gamma (fit)
# --------------------------------------------------------------------------


def _oustaloup_power(gamma: float, lo: float, hi: float, order: int) -> tuple[NDArray, NDArray]:
    """Zero and pole magnitudes of Oustaloup's filter for ``sigma**gamma`` on [lo, hi]."""
    k = np.arange(-order, order + 1)
    span = hi / lo
    zeros = lo * span ** ((k + order + 0.5 * (1 - gamma)) / (2 * order + 1))
    poles = lo * span ** ((k + order + 0.5 * (1 + gamma)) / (2 * order + 1))
    return zeros, poles


def _refined_power(gamma: float, lo: float, hi: float, order: int) -> tuple[NDArray, NDArray]:
    """Zero and pole magnitudes of Xue's refined filter (b=10, d=9) for ``sigma**gamma``."""
    if gamma < 0:
        zeros, poles = _refined_power(-gamma, lo, hi, order)
        return poles, zeros
    b, d = 10.0, 9.0
    k = np.arange(1, order + 1)
    wu = math.sqrt(hi / lo)
    zeros = lo * wu ** ((2 * k - 1 - gamma) / order)
    poles = lo * wu ** ((2 * k - 1 + gamma) / order)
    # Quadratic correction (d s^2 + b wh s) / (d (1-g) s^2 + b wh s + d g):
    # zeros 0 and -b wh / d; poles the (real, negative) roots of the denominator.
    quad_poles = -np.roots([d * (1 - gamma), b * hi, d * gamma]).real
    return np.concatenate([zeros, [0.0, b * hi / d]]), np.concatenate([poles, quad_poles])


def _shifted(power: Callable[..., tuple[NDArray, NDArray]]) -> Callable[..., CoreFactor]:
    """Turn a ``sigma**gamma`` filter into a core factor via ``sigma = 1 + x``.

    A root of the filter at ``sigma = -w`` sits at ``x = -(1 + w)``; dividing by
    the filter's value at ``sigma = 1`` makes the factor exactly 1 at ``x = 0``
    (the normalised-factor form does this without computing that value).
    """

    def build(gamma: float, nu_lo: float, nu_hi: float, order: int) -> CoreFactor:
        zeros, poles = power(gamma, nu_lo, nu_hi, order)
        return CoreFactor(tuple(1.0 + zeros), tuple(1.0 + poles))

    build.__doc__ = power.__doc__
    return build


#: |log| of a root location beyond which it is meaningless (and exp overflows).
_THETA_MAX = 200.0


def _roots(theta: NDArray, n: int) -> tuple[NDArray, NDArray]:
    # Unconstrained steps can fling a useless root far outside the band;
    # clipping keeps exp finite, and such a root only adds a constant factor.
    e = np.exp(np.clip(theta, -_THETA_MAX, _THETA_MAX))
    return e[:n], e[n:]


def _fit_residual(theta: NDArray, x: NDArray, target: NDArray, n: int) -> NDArray:
    z, p = _roots(theta, n)
    val = np.log1p(x[:, None] / z).sum(axis=1) - np.log1p(x[:, None] / p).sum(axis=1)
    r = val - target
    return np.concatenate([r.real, r.imag])


def _fit_jacobian(theta: NDArray, x: NDArray, target: NDArray, n: int) -> NDArray:
    z, p = _roots(theta, n)
    # d/d(log z) log(1 + x/z) = -x/(z + x); the pole terms enter with + sign.
    jz = -x[:, None] / (z + x[:, None])
    jp = x[:, None] / (p + x[:, None])
    jac = np.concatenate([jz, jp], axis=1)
    return np.concatenate([jac.real, jac.imag], axis=0)


@lru_cache(maxsize=4096)
def _fit_cached(gamma: float, nu_lo: float, nu_hi: float, per_decade: int) -> CoreFactor:
    lo = max(nu_lo, _NU_TRIVIAL)
    decades = max(math.log10(nu_hi / lo), 1.0)
    n = max(2, math.ceil(per_decade * decades))
    # Start from an Oustaloup interlacing of the same size on [1, nu_hi]: the
    # singularities of (1 + x)**gamma lie on x <= -1.
    k = np.arange(n)
    span = max(nu_hi, 10.0)
    z0 = 1.0 + span ** ((k + 0.5 * (1 - gamma)) / n)
    p0 = 1.0 + span ** ((k + 0.5 * (1 + gamma)) / n)
    nu = np.logspace(math.log10(nu_lo), math.log10(nu_hi), _points(nu_lo, nu_hi))
    x = 1j * nu
    target = gamma * np.log1p(x)
    theta0 = np.log(np.concatenate([z0, p0]))
    # Levenberg-Marquardt on log-locations: positivity (hence stability) is
    # built into the parameterisation.
    z, p = _roots(_levenberg_marquardt(theta0, x, target, n), n)
    return CoreFactor(tuple(z), tuple(p))


def _levenberg_marquardt(
    theta: NDArray, x: NDArray, target: NDArray, n: int, max_iter: int = 400
) -> NDArray:
    """Minimise ``|_fit_residual|^2`` from ``theta``, to convergence.

    Written out rather than taken from MINPACK (``scipy.optimize.least_squares``)
    for reproducibility: the valley of this fit is so flat that MINPACK's
    iterates, whose rounding depends on how its work arrays happen to be
    aligned in memory, ended at visibly different fits in different
    processes. The normal equations are formed with ``einsum`` and solved
    directly, which gave bit-identical fits whatever the allocation history;
    iterating to a relative decrease below 1e-10 also reaches a residual about
    50 times smaller than the former 100-evaluation cap did.
    """
    r = _fit_residual(theta, x, target, n)
    cost = float(np.einsum("k,k->", r, r))
    mu = 1e-3
    for _ in range(max_iter):
        J = _fit_jacobian(theta, x, target, n)
        jtj = np.einsum("ki,kj->ij", J, J)
        grad = np.einsum("ki,k->i", J, r)
        scale = np.diag(np.diag(jtj))
        while True:
            trial = theta + np.linalg.solve(jtj + mu * scale, -grad)
            r_trial = _fit_residual(trial, x, target, n)
            c_trial = float(np.einsum("k,k->", r_trial, r_trial))
            if c_trial < cost:
                converged = cost - c_trial <= 1e-10 * cost
                theta, r, cost, mu = trial, r_trial, c_trial, max(mu / 3.0, 1e-12)
                if converged:
                    return theta
                break
            mu *= 4.0
            if mu > 1e12:  # no downhill step left: a minimum to rounding
                return theta
    return theta


def _points(lo: float, hi: float) -> int:
    return max(50, math.ceil(_FIT_POINTS_PER_DECADE * math.log10(hi / lo)))


def _fit(gamma: float, nu_lo: float, nu_hi: float, order: int) -> CoreFactor:
    """Least-squares fit of ``log (1 + x)**gamma`` on ``x = j nu``, nu in [nu_lo, nu_hi]."""
    # Rounding the key lets repeated designs (the same chi in a GA) share a fit
    # without changing the result beyond 1e-12 relative.
    key = (round(gamma, 12), float(f"{nu_lo:.12e}"), float(f"{nu_hi:.12e}"), order)
    return _fit_cached(*key)


#: Registry of core approximations: ``name -> builder(gamma, nu_lo, nu_hi, order)``.
METHODS: dict[str, Callable[[float, float, float, int], CoreFactor]] = {
    "fit": _fit,
    "oustaloup": _shifted(_oustaloup_power),
    "refined_oustaloup": _shifted(_refined_power),
}

#: Default ``order`` per method: 2 pairs/decade for the fit; FOMCON's N = 5.
DEFAULT_ORDERS: dict[str, int] = {"fit": 2, "oustaloup": 5, "refined_oustaloup": 5}


def approx_core(gamma: float, nu_lo: float, nu_hi: float, settings: ApproxSettings) -> CoreFactor:
    """Approximate ``(1 + x)**gamma`` for ``x = j nu``, ``nu`` in [nu_lo, nu_hi].

    Parameters
    ----------
    gamma : float
        Exponent, ``-1 < gamma < 1``.
    nu_lo, nu_hi : float
        Dimensionless band, ``0 < nu_lo < nu_hi``.
    settings : ApproxSettings
        Method and order (its ``wb``, ``wh`` are not used here: the callers map
        them to ``nu``).

    Returns
    -------
    CoreFactor
        Equal to 1 at ``x = 0``; all roots real and negative.
    """
    gamma = check_open_interval("gamma", gamma, -1.0, 1.0)
    nu_lo = check_positive("nu_lo", nu_lo)
    nu_hi = check_positive("nu_hi", nu_hi)
    if not nu_hi > nu_lo:
        raise ValueError(f"nu_hi must be > nu_lo = {nu_lo}, got {nu_hi!r}")
    if gamma == 0.0:
        return CoreFactor((), ())
    return METHODS[settings.method](gamma, nu_lo, nu_hi, settings.order)


# --------------------------------------------------------------------------
# State-space assembly
# --------------------------------------------------------------------------


def zpk_ss(zeros: NDArray, poles: NDArray, gain: float) -> control.StateSpace:
    """State-space cascade of first-order sections for ``gain * prod(s - z)/prod(s - p)``.

    Parameters
    ----------
    zeros, poles : array_like of float
        Real zeros and poles in rad/s (``len(zeros) <= len(poles)``).
    gain : float
        Leading coefficient ``k`` of the zpk form.

    Returns
    -------
    control.StateSpace
        Lower-triangular realisation; no polynomial is formed, so roots
        spanning many decades keep their accuracy.

    Notes
    -----
    Each section is ``(s - z)/(s - p) = 1 + (p - z)/(s - p)`` or ``1/(s - p)``;
    the cascade is built directly as a lower-triangular ``A``.
    """
    zeros = np.asarray(zeros, dtype=float)
    poles = np.asarray(poles, dtype=float)
    if zeros.size > poles.size:
        raise ValueError(f"zeros: at most len(poles) = {poles.size} allowed, got {zeros.size}")
    n = poles.size
    # Section i maps input v_i to v_{i+1} = c_i x_i + d_i v_i, x_i' = p_i x_i + v_i.
    c = np.ones(n)
    d = np.zeros(n)
    c[: zeros.size] = poles[: zeros.size] - zeros
    d[: zeros.size] = 1.0
    A = np.diag(poles)
    B = np.zeros((n, 1))
    C = np.zeros((1, n))
    # Running row vector of how v_i depends on the states, and its feedthrough.
    row = np.zeros(n)
    feed = 1.0
    for i in range(n):
        A[i, :] += row
        B[i, 0] = feed
        row = d[i] * row
        row[i] += c[i]
        feed = d[i] * feed
    C[0, :] = gain * row
    import control

    return control.ss(A, B, C, np.array([[gain * feed]]))


def _core_in_s_lag(core: CoreFactor, T: float) -> tuple[NDArray, NDArray, float]:
    # 1 + T s / w = (T/w) (s + w/T): the leading gains multiply to prod(p)/prod(z).
    z = np.asarray(core.zeros)
    p = np.asarray(core.poles)
    return -z / T, -p / T, float(np.prod(p / z)) if z.size else 1.0


def _core_in_s_inverse(core: CoreFactor, a: float) -> tuple[NDArray, NDArray, float]:
    # 1 + a/(s w) = (s + a/w)/s; equal numbers of zeros and poles cancel the s.
    z = np.asarray(core.zeros)
    p = np.asarray(core.poles)
    return -a / z, -a / p, 1.0


def approx_fractional_power(gamma: float, settings: ApproxSettings) -> control.StateSpace:
    """Method's filter for the bare operator ``s**gamma``, ``|gamma| < 1``, on [wb, wh].

    For inspection and comparison with published filters only: the loop never
    uses a bare fractional integrator (its finite DC gain would leave an offset
    under load; see the module docstring).

    Parameters
    ----------
    gamma : float
        Order, ``-1 < gamma < 1``.
    settings : ApproxSettings
        ``method`` must be ``"oustaloup"`` or ``"refined_oustaloup"``.
    """
    gamma = check_open_interval("gamma", gamma, -1.0, 1.0)
    powers = {"oustaloup": _oustaloup_power, "refined_oustaloup": _refined_power}
    if settings.method not in powers:
        raise ValueError(
            f"settings.method must be one of {sorted(powers)}, got {settings.method!r}"
        )
    zeros, poles = powers[settings.method](gamma, settings.wb, settings.wh, settings.order)
    sys = zpk_ss(-zeros, -poles, 1.0)
    # Normalise to |H(j w)| = w**gamma at the geometric centre of the band.
    wc = math.sqrt(settings.wb * settings.wh)
    return sys * (wc**gamma / abs(complex(sys(1j * wc))))


def _lag_sections(T: float, m: int) -> control.StateSpace:
    poles = np.full(m, -1.0 / T)
    return zpk_ss(np.array([]), poles, T**-m)


def approx_lag(T: float, order: float, gain: float, settings: ApproxSettings) -> control.StateSpace:
    """Rational approximation of ``gain / (T s + 1)**order``.

    Parameters
    ----------
    T : float
        Time constant in seconds, > 0.
    order : float
        Real order, > 0. Its integer part is kept exact; only the fractional
        part is approximated, on the band ``[wb, wh]`` rad/s.
    gain : float
        Static gain, finite. The approximation has exactly this DC gain.
    settings : ApproxSettings

    Returns
    -------
    control.StateSpace
        Stable; strictly proper when ``order >= 1``.

    Examples
    --------
    >>> g = approx_lag(20.0, 0.5, 2.0, ApproxSettings())
    >>> round(float(g.dcgain()), 12)
    2.0
    """
    T = check_positive("T", T)
    order = check_positive("order", order)
    gain = check_real("gain", gain)
    if not isinstance(settings, ApproxSettings):
        raise ValueError(f"settings must be an ApproxSettings, got {settings!r}")
    return _approx_lag(T, order, gain, settings)


# A GA job keeps chi, plant and model fixed, so the three lags of a design
# (Gp1, the model and the plant) repeat for every design of the job; building
# them took a fifth of an approximated evaluation. Callers only combine the
# returned object into new ones (series, parallel, scaling), never mutate it.
@lru_cache(maxsize=256)
def _approx_lag(
    T: float, order: float, gain: float, settings: ApproxSettings
) -> control.StateSpace:
    m = math.floor(order)
    f = order - m
    core = approx_core(-f, T * settings.wb, T * settings.wh, settings)
    z, p, k = _core_in_s_lag(core, T)
    frac = zpk_ss(z, p, k)
    import control

    sys = frac if m == 0 else control.series(frac, _lag_sections(T, m))
    # The factor form is exactly 1 at s = 0 in exact arithmetic; correct the
    # rounding so that Km is met to the last bit: a DC error in Gp1 leaves an
    # offset under load (see the module docstring).
    return sys * (gain / float(np.real(sys.dcgain())))


def approx_fopi(kp: float, ki: float, lam: float, settings: ApproxSettings) -> control.StateSpace:
    """Rational approximation of the [PI]^lam controller ``(kp + ki/s)**lam``.

    Parameters
    ----------
    kp : float
        Proportional gain, > 0.
    ki : float
        Integral gain in 1/s, > 0.
    lam : float
        Order in the open interval (0, 2).
    settings : ApproxSettings

    Returns
    -------
    control.StateSpace
        ``kp**lam * (s + a)/s * F(s)``, ``a = ki/kp``, where ``F`` approximates
        ``(1 + a/s)**(lam - 1)`` on ``[wb, wh]`` rad/s and is exactly 1 at
        ``s = inf``. The pole at ``s = 0`` is exact.

    Examples
    --------
    >>> c = approx_fopi(1.0, 0.1, 1.0, ApproxSettings())
    >>> c.poles().real.tolist()
    [0.0]
    """
    kp = check_positive("kp", kp)
    ki = check_positive("ki", ki)
    lam = check_open_interval("lam", lam, *LAMBDA_RANGE)
    a = ki / kp
    core = approx_core(lam - 1.0, a / settings.wh, a / settings.wb, settings)
    z, p, k = _core_in_s_inverse(core, a)
    integrator = zpk_ss(np.array([-a]), np.array([0.0]), 1.0)
    import control

    return control.series(zpk_ss(z, p, k), integrator) * kp**lam
