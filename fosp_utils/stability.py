r"""Exact closed-loop stability of the irrational loop by the argument principle.

No rational approximation is involved: the characteristic function

.. math:: \Delta(s) = 1 + G_c(s)\,\bigl(G(s) + G_3(s)\bigr)

is evaluated exactly (principal branches, as in :mod:`fosp_utils.models`) along
the imaginary axis, and its right-half-plane zeros are counted from the phase
change of :math:`\Delta(i\omega)`.

Structure of :math:`\Delta`
---------------------------
Expand ``G + G3 = G + Gp1 - Gp1 Gp2`` into lag terms,

.. math:: H(s) = G + G_3 = \sum_j c_j\,(\tau_j s + 1)^{-p_j},

namely ``(K, T, n)``, ``(Km, Tm, chi)`` and ``(-Km, Tm, nm)``. Terms with the
same ``(tau, p)`` are merged exactly, so a perfect model leaves the single term
``(K, T, chi)`` and ``chi = nm`` leaves ``(K, T, n)``. ``H(0) = K``. With
``Gc = s**-lam (kp s + ki)**lam`` the loop transfer is ``L = Gc H`` and
``Delta = 1 + L`` is analytic in ``Re s > 0``, conjugate-symmetric
(``Delta(conj s) = conj Delta(s)``) and real on the positive real axis, where
it has the sign of ``K`` near 0 and tends to 1 at infinity.

Counting formula
----------------
Take the region ``D = {eps < |s| < Omega, Re s > 0}``. ``Delta`` has no poles in
``D``, so the number of zeros ``Z`` in ``D`` is the winding of ``Delta`` along
the positively oriented boundary of ``D``. By conjugate symmetry the lower half
of the boundary contributes as much as the upper half, and the upper half runs
from the real point ``Omega`` along the big arc to ``i Omega``, down the axis to
``i eps``, and along the small quarter circle to the real point ``eps``. Hence

.. math::

    Z = \frac{1}{\pi}\Bigl[A_\Omega - \varphi_+ + Q_\varepsilon\Bigr],

where

* :math:`\varphi_+` is the continuous phase change of :math:`\Delta(i\omega)`
  as :math:`\omega` goes from :math:`\varepsilon` to :math:`\Omega`;
* :math:`A_\Omega` is the phase change along the big arc, from the real point
  :math:`\Omega` to :math:`i\Omega`;
* :math:`Q_\varepsilon` is the phase change along the small quarter circle,
  from :math:`i\varepsilon` to the real point :math:`\varepsilon`.

The end pieces are settled by rigorous bounds, not by sampling (next section).
In the asymptotic limit (:math:`\Delta \to 1` on the arc, and
:math:`\Delta \approx k_i^\lambda K s^{-\lambda}` with :math:`K > 0` on the
quarter circle), :math:`A_\Omega \to 0` and :math:`Q_\varepsilon \to \lambda\pi/2`,
which gives the familiar form

.. math:: Z = \frac{\lambda\pi - 2\varphi_+}{2\pi}.

With the phase :math:`\psi` of :math:`\Delta(i\omega)` unwrapped from its value
:math:`a_\varepsilon` at :math:`i\varepsilon`, the exact formula used in the
code is :math:`Z = (\operatorname{Arg}\Delta(i\Omega) - \psi(\Omega) + \arg C)/\pi`,
with :math:`\arg C = 0` for ``K > 0`` and ``pi`` for ``K < 0``.

End pieces and the choice of eps and Omega
------------------------------------------
Both ends use bounds that hold on the whole closed right half plane, and that
are monotone in ``|s|``. If they hold at radius ``Omega`` they hold for every
``|s| >= Omega``, so there is no zero beyond ``Omega``; likewise below ``eps``.
On ``Re s >= 0`` one has ``|tau s + 1| >= tau |s|``, ``|tau s + 1| >= 1``, and
``|arg(kp + ki/s)| <= asin(ki / (kp |s|))``.

Big arc, either of:

(a) magnitude: ``(kp + ki/Omega)**lam * sum_j |c_j| (tau_j Omega)**-p_j <= 0.1``.
    Then ``|Delta - 1| <= 0.1``, so ``Delta`` has no zero there, and
    ``A_Omega = Arg Delta(i Omega)`` (principal value).
(b) sector: let ``D`` be the lag term of lowest order ``p_D`` (needs ``c_D > 0``)
    and ``r`` a bound on ``|sum_{j != D} term_j / term_D|``. If
    ``lam asin(ki/(kp Omega)) + p_D pi/2 + asin(r) <= pi - m`` with
    ``m = 1e-3``, the phase of ``L`` stays inside ``(-pi, pi)``. Then ``1 + L``
    never vanishes, and its phase lies between 0 and that of ``L``, so again
    ``A_Omega = Arg Delta(i Omega)``.

Case (b) is what makes small ``chi`` tractable: ``|L|`` then decays like
``omega**-chi``, and (a) alone could need ``Omega`` beyond the float range.

Small quarter circle, either of:

(a') magnitude: ``Delta = C s**-lam (1 + eta)`` with ``C = ki**lam K`` and
     ``|eta| <= 1/4`` on ``|s| <= eps``. Here ``eta`` is bounded with
     ``|(1+z)**lam - 1| <= lam |z| (1+|z|)**max(0, lam-1)`` for ``Re z >= 0``,
     and ``|H(s)/K - 1| <= mu = sum_j |c_j| p_j tau_j |s| / |K|``. Then
     ``|Delta| >= 0.75 |C| |s|**-lam > 0`` inside, and
     ``Q_eps = arg C - a_eps``, with ``a_eps`` the branch of
     ``arg Delta(i eps)`` within ``asin(1/4)`` of ``arg C - lam pi/2``.
(b') sector (``K > 0``): ``lam pi/2 + asin(mu) <= pi - m``. The phase of ``L``
     then stays in ``(-pi, pi)``, so ``Q_eps = -Arg Delta(i eps)``.

Case (b') is what makes small ``lam`` tractable. Condition (a') needs
``eps**lam <~ ki**lam K / 4``, e.g. ``eps ~ 1e-60 ki`` for ``lam = 0.01``.

``Omega`` is the smallest and ``eps`` the largest radius at which a condition
holds, searched on a grid of 0.1 decade. The search starts a decade outside
the corner frequencies ``ki/kp`` and ``1/tau_j``. Condition (a) or (a') is
preferred when it costs at most 30 more decades, so that margins and the
closest approach fall inside the sampled band. Both end checks are repeated
on the computed ``Delta(i eps)`` and ``Delta(i Omega)``; a failure clears
``converged``.

Phase unwrapping
----------------
The phase rate ``d psi / d ln(omega) = Im(s Delta'(s) / Delta(s))`` is also
available in closed form. The samples, log-spaced at 4 per decade, are
bisected wherever the rate-predicted (trapezoidal) phase step of an interval
exceeds ``max_step``, or disagrees with the observed wrapped step by more than
``agree_tol``. The rate then tells which branch the observed step is on.

A single zero near the axis swings the phase by about ``pi`` within an
``omega``-width of its distance from the axis. Both tests then fire, and
bisection resolves the swing. A zero on the axis itself leaves an interval
that cannot be resolved: ``converged`` is False and ``min_abs_delta`` is
about 0.

One failure mode is not caught: two zeros within one final interval of the
axis, at almost the same frequency, whose swings add up to a multiple of
``2 pi`` with small rates at both ends. This is non-generic.

The same bisection is offered for any function with a closed-form phase
rate by :func:`unwrap_phase` (the Smith-predictor baseline uses it).

Populations
-----------
:func:`check_stability_batch` tests many designs on one plant and model at
once: their samples are concatenated, bisected in shared rounds (a design
whose intervals all pass receives no new samples), and their crossings are
refined together. :func:`check_stability` is a batch of one. All arithmetic
is elementwise and every reduction runs over one design's samples, so each
result is the same, bit for bit, whatever the batch around it. One numpy
detail matters for that: a complex product is not bitwise commutative (it
uses fused multiply-adds), and numpy evaluates ``a * (b + c)`` in place,
operands swapped, when the temporary is large; such temporaries are named.

Margins follow python-control's ``stability_margins`` conventions: the phase
margin of smallest magnitude over all gain crossovers ``|L| = 1``, and the
gain margin ``1/|L|`` closest to 1 (in log) over all crossings of the negative
real axis. Each is NaN if no crossing lies in the sampled band.

Verification
------------
``tests/stability_test.py`` checks the count against oracles that share no
code with this module:

* Routh-Hurwitz and numpy roots on ``s (Ts+1)**n + K (kp s + ki)``
  (``lam = 1``, ``chi = nm``, including ``K < 0``, where the count is odd);
* the phase-bound theorem for ``lam + chi <= 2`` (hypothesis);
* mpmath contour integrals of ``Delta'/Delta`` and ``findroot``;
* a brute-force winding count, by ``np.unwrap`` on a densely sampled D-contour,
  with ``Delta`` taken from :func:`fosp_utils.models.loop_responses`, for
  model mismatch.

References
----------
.. [1] Z. Wu, J. Yuan, Y. Chen, D. Li, Y. Q. Chen, "Fractional order [PI]
   controller and Smith-like predictor design for a class of high order
   systems", Eqs. (1)-(6).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from fosp_utils._validate import check_positive, check_real
from fosp_utils.models import Design, Plant

__all__ = [
    "PhaseSamples",
    "StabilityResult",
    "check_stability",
    "check_stability_batch",
    "lag_terms",
    "unwrap_phase",
]

_LN10 = math.log(10.0)
#: candidate radii, log10, for eps and Omega (0.1-decade grid)
_LOG10_GRID = np.round(np.arange(-3000, 3001) * 0.1, 1)
#: angular safety margin (rad) of the sector conditions (b), (b')
_SECTOR_MARGIN = 1e-3
_GRID_STEP = 0.1
#: prefer the magnitude conditions if they cost at most this many extra decades
_PREFER_MAGNITUDE_DECADES = 30.0
#: |Delta - 1| bound required on the big arc by condition (a)
_ARC_MAGNITUDE = 0.1


class StabilityResult(NamedTuple):
    """Outcome of :func:`check_stability`.

    Attributes
    ----------
    stable : bool
        True iff ``rhp_zeros == 0``, the axis is not (near-)marginal and the
        phase unwrapping converged.
    rhp_zeros : int
        Number of zeros of ``Delta`` in the open right half plane (principal
        sheet), counted with multiplicity.
    min_abs_delta : float
        Closest approach of ``Delta(i omega)`` to 0 for ``omega > 0``
        (dimensionless; this is also the distance of the Nyquist curve of ``L``
        from -1). Outside the sampled band a rigorous lower bound is used
        instead.
    omega_min_delta : float
        Frequency in rad/s of that closest sampled approach.
    phase_margin_deg : float
        Phase margin of ``L = Gc (G + G3)`` in degrees, or NaN.
    omega_gc : float
        Gain-crossover frequency in rad/s, or NaN.
    gain_margin : float
        Gain margin of ``L`` (factor, not dB), or NaN.
    omega_pc : float
        Phase-crossover frequency in rad/s, or NaN.
    marginal : bool
        ``min_abs_delta <= marginal_tol``: a zero on (or numerically on) the
        imaginary axis.
    converged : bool
        Every interval passed the unwrapping test, and the end checks held.
    winding : float
        Zero count before rounding. Its distance from an integer is a
        diagnostic.
    eps, omega_max : float
        Ends of the sampled band, in rad/s.
    n_eval : int
        Number of frequencies at which ``Delta`` was evaluated.
    """

    stable: bool
    rhp_zeros: int
    min_abs_delta: float
    omega_min_delta: float
    phase_margin_deg: float
    omega_gc: float
    gain_margin: float
    omega_pc: float
    marginal: bool
    converged: bool
    winding: float
    eps: float
    omega_max: float
    n_eval: int


def lag_terms(plant: Plant, model: Plant, chi: float) -> list[tuple[float, float, float]]:
    """Lag terms ``(c, tau, p)`` with ``G + G3 = sum c (tau s + 1)**-p``.

    Equal ``(tau, p)`` are merged exactly, and zero coefficients dropped. A
    perfect model therefore returns ``[(K, T, chi)]``, and ``chi = nm``
    returns ``[(K, T, n)]``.

    Parameters
    ----------
    plant, model : Plant
        Real plant ``(K, T, n)`` and predictor model ``(Km, Tm, nm)``.
    chi : float
        Order of ``Gp1``.
    """
    merged: dict[tuple[float, float], float] = {}
    for c, tau, p in (
        (plant.K, plant.T, plant.n),
        (model.K, model.T, chi),
        (-model.K, model.T, model.n),
    ):
        merged[(tau, p)] = merged.get((tau, p), 0.0) + c
    return [(c, tau, p) for (tau, p), c in merged.items() if c != 0.0]


class _Loop:
    """Vectorised ``L`` and ``d log Delta / d x`` on ``s = i exp(x)``, for one design.

    A batch of one of :class:`_BatchLoop`, so that one design and a population
    share one code path (and their results agree bit for bit).
    """

    def __init__(self, kp: float, ki: float, lam: float, terms: list) -> None:
        self._batch = _BatchLoop(np.array([kp]), np.array([ki]), np.array([lam]), [terms])

    def __call__(self, x: NDArray[np.float64]) -> tuple[NDArray, NDArray]:
        x = np.asarray(x, dtype=float)
        return self._batch(x, np.zeros(x.shape, dtype=int))


def _natural_band(kp: float, ki: float, terms: list) -> tuple[float, float]:
    """Corner frequencies (rad/s) of the loop: ``ki/kp`` and every ``1/tau``."""
    corners = [ki / kp] + [1.0 / t[1] for t in terms]
    return min(corners), max(corners)


def _arc_tests(lnr: NDArray, kp: float, ki: float, lam: float, terms: list) -> tuple:
    """Conditions (a), (b) on arcs of radius ``exp(lnr)``, and the ``|Delta|`` bounds they give."""
    c = np.array([abs(t[0]) for t in terms])[:, None]
    tau = np.array([t[1] for t in terms])[:, None]
    p = np.array([t[2] for t in terms])[:, None]
    ln_gc = lam * np.log(kp + ki * np.exp(-lnr))
    # log-sum-exp of ln|c| - p ln(tau Omega): no overflow up to 1e300
    e = np.log(c) - p * (np.log(tau) + lnr)
    emax = e.max(axis=0)
    bound = np.exp(ln_gc + emax + np.log(np.exp(e - emax).sum(axis=0)))
    ok_a = bound <= _ARC_MAGNITUDE
    tail_a = 1.0 - bound
    iD = int(np.argmin(p[:, 0]))
    cD = terms[iD][0]
    if cD <= 0.0:
        return ok_a, np.zeros_like(ok_a), tail_a, np.zeros_like(tail_a)
    pD, tD = p[iD, 0], tau[iD, 0]
    others = np.arange(len(terms)) != iD
    r = np.zeros_like(lnr)
    if others.any():
        with np.errstate(over="ignore"):
            ln_r = (
                np.log(c[others] / abs(cD))
                + pD * np.log1p(tD * np.exp(lnr))
                - p[others] * (np.log(tau[others]) + lnr)
            )
            r = np.exp(ln_r).sum(axis=0)
    qgc = np.minimum(1.0, ki / kp * np.exp(-lnr))
    m = np.pi - (lam * np.arcsin(qgc) + pD * np.pi / 2 + np.arcsin(np.minimum(1.0, r)))
    ok_b = (r < 1.0) & (m >= _SECTOR_MARGIN)
    return ok_a, ok_b, tail_a, _sector_distance(m)


def _indent_tests(lnr: NDArray, kp: float, ki: float, lam: float, terms: list, K: float) -> tuple:
    """Conditions (a'), (b') on half discs of radius ``exp(lnr)``, and their ``|Delta|`` bounds."""
    eps = np.exp(lnr)
    mu = sum(abs(c) * p * tau for c, tau, p in terms) / abs(K) * eps
    z = kp / ki * eps
    with np.errstate(over="ignore", under="ignore"):
        ln_c_over = lam * (math.log(ki) - lnr) + math.log(abs(K))  # ln(|C| eps**-lam)
        eta = (
            np.exp(-ln_c_over)
            + lam * z * (1.0 + z) ** max(0.0, lam - 1.0) * (1.0 + mu)
            + mu
        )
        tail_a = 0.75 * np.exp(np.minimum(ln_c_over, 690.0))
    ok_a = eta <= 0.25
    if K <= 0.0:
        return ok_a, np.zeros_like(ok_a), tail_a, np.zeros_like(tail_a)
    m = np.pi - (lam * np.pi / 2 + np.arcsin(np.minimum(1.0, mu)))
    ok_b = (mu < 1.0) & (m >= _SECTOR_MARGIN)
    return ok_a, ok_b, tail_a, _sector_distance(m)


def _sector_distance(m: NDArray) -> NDArray:
    # |1 + L| when arg L is at least m away from pi: >= sin m, and >= 1 once m >= pi/2
    return np.where(m >= np.pi / 2, 1.0, np.sin(np.clip(m, 0.0, np.pi / 2)))


def _pick_radius(lnr: NDArray, tests, first: int) -> tuple[float, bool, float]:
    """First radius along ``lnr`` (ordered outward from the corners) passing a test.

    The magnitude test wins if it passes within ``_PREFER_MAGNITUDE_DECADES``
    of the sector test. The tests are evaluated on growing windows, because
    most designs settle within a few decades of their corners: the first
    ``first`` radii, then all. The tests are elementwise in the radius, so a
    caller that already tried the first window (and saw it not settle) may
    pass ``first=lnr.size``: the same result.
    """
    far = int(round(_PREFER_MAGNITUDE_DECADES / _GRID_STEP))
    n = lnr.size
    for hi in (min(n, first), n):
        ok_a, ok_b, tail_a, tail_b = tests(lnr[:hi])
        ia = int(np.argmax(ok_a)) if ok_a.any() else None
        ib = int(np.argmax(ok_b)) if ok_b.any() else None
        if ia is not None or (ib is not None and ib + far < hi) or hi == n:
            break
    if ia is not None and (ib is None or ia - ib <= far):
        k, mag = ia, True
    elif ib is not None:
        k, mag = ib, False
    else:
        # only with negative gains and an order near zero: no bound in range
        return float(np.exp(lnr[-1])), True, 0.0
    tail = max(tail_a[k] if ok_a[k] else 0.0, tail_b[k] if ok_b[k] else 0.0)
    return float(np.exp(lnr[k])), mag, float(tail)


def _choose_omega(
    kp: float, ki: float, lam: float, terms: list, tried: bool = False
) -> tuple[float, bool, float]:
    """Return ``(Omega, magnitude_condition_used, lower_bound_of_|Delta|_beyond)``.

    ``tried``: the first window was tested already (:func:`_choose_bands`).
    """
    # never stop below the corners: margins and the closest approach live there
    lo = int(np.searchsorted(_LOG10_GRID, math.log10(10.0 * _natural_band(kp, ki, terms)[1])))
    lnr = _LOG10_GRID[lo:] * _LN10
    return _pick_radius(lnr, lambda v: _arc_tests(v, kp, ki, lam, terms),
                        lnr.size if tried else _WINDOW)


def _choose_eps(
    kp: float, ki: float, lam: float, terms: list, K: float, tried: bool = False
) -> tuple[float, bool, float]:
    """Return ``(eps, magnitude_condition_used, lower_bound_of_|Delta|_below)``.

    ``tried``: the first window was tested already (:func:`_choose_bands`).
    """
    hi = int(np.searchsorted(_LOG10_GRID, math.log10(0.1 * _natural_band(kp, ki, terms)[0])))
    lnr = _LOG10_GRID[hi::-1] * _LN10
    return _pick_radius(lnr, lambda v: _indent_tests(v, kp, ki, lam, terms, K),
                        lnr.size if tried else _WINDOW)


#: Radii tried at once, per design, by the batched radius search (8 decades)
_WINDOW = 80


def _first_pass(ok_a: NDArray, ok_b: NDArray, tail_a: NDArray, tail_b: NDArray,
                lnr: NDArray) -> list:
    """:func:`_pick_radius` on each row's first window; None where it needs more radii."""
    far = int(round(_PREFER_MAGNITUDE_DECADES / _GRID_STEP))
    any_a, any_b = ok_a.any(axis=1), ok_b.any(axis=1)
    ia_all, ib_all = np.argmax(ok_a, axis=1), np.argmax(ok_b, axis=1)
    out = []
    for j in range(lnr.shape[0]):
        ia = int(ia_all[j]) if any_a[j] else None
        ib = int(ib_all[j]) if any_b[j] else None
        if not (ia is not None or (ib is not None and ib + far < _WINDOW)):
            out.append(None)
            continue
        if ia is not None and (ib is None or ia - ib <= far):
            k, mag = ia, True
        else:
            k, mag = ib, False
        tail = max(tail_a[j, k] if ok_a[j, k] else 0.0, tail_b[j, k] if ok_b[j, k] else 0.0)
        out.append((float(np.exp(lnr[j, k])), mag, float(tail)))
    return out


def _choose_bands(designs: Sequence[Design], all_terms: list, K: float) -> list:
    """``(_choose_omega, _choose_eps)`` of every design, the first windows in one batch.

    The same operations as :func:`_arc_tests` and :func:`_indent_tests`, on one
    row of radii per design; designs whose first window does not settle, or
    whose candidates end within it, take the one-design route.
    """
    m = len(designs)
    omega: list = [None] * m
    eps: list = [None] * m
    n_grid = _LOG10_GRID.size
    steps = np.arange(_WINDOW)
    lo = np.array([int(np.searchsorted(_LOG10_GRID, math.log10(
        10.0 * _natural_band(d.kp, d.ki, t)[1]))) for d, t in zip(designs, all_terms, strict=True)])
    hi = np.array([int(np.searchsorted(_LOG10_GRID, math.log10(
        0.1 * _natural_band(d.kp, d.ki, t)[0]))) for d, t in zip(designs, all_terms, strict=True)])
    kp = np.array([d.kp for d in designs])[:, None]
    ki = np.array([d.ki for d in designs])[:, None]
    lam = np.array([d.lam for d in designs])[:, None]
    # rows whose range is longer than a window get their first window here
    arc_batched = (n_grid - lo > _WINDOW).tolist()
    indent_batched = (hi + 1 > _WINDOW).tolist()
    # big arc, grouped by the structure of the lag terms
    groups: dict[tuple, list[int]] = {}
    for j, t in enumerate(all_terms):
        if arc_batched[j]:
            iD = int(np.argmin([x[2] for x in t]))
            groups.setdefault((len(t), iD, t[iD][0] > 0.0), []).append(j)
    for (nt, iD, positive), rows in groups.items():
        r = np.array(rows)
        lnr = _LOG10_GRID[lo[r][:, None] + steps] * _LN10
        c = np.array([[abs(all_terms[j][i][0]) for j in rows] for i in range(nt)])[:, :, None]
        tau = np.array([[all_terms[j][i][1] for j in rows] for i in range(nt)])[:, :, None]
        p = np.array([[all_terms[j][i][2] for j in rows] for i in range(nt)])[:, :, None]
        cD = np.array([all_terms[j][iD][0] for j in rows])[:, None]
        res = _first_pass(*_arc_rows(lnr, kp[r], ki[r], lam[r], c, tau, p, iD, cD, positive), lnr)
        for j, v in zip(rows, res, strict=True):
            omega[j] = v
    # small quarter circle
    rows = [j for j in range(m) if indent_batched[j]]
    if rows:
        r = np.array(rows)
        lnr = _LOG10_GRID[hi[r][:, None] - steps] * _LN10
        mu0 = np.array([sum(abs(c) * p * tau for c, tau, p in all_terms[j]) / abs(K)
                        for j in rows])[:, None]
        log_ki = np.array([math.log(designs[j].ki) for j in rows])[:, None]
        expo = [max(0.0, designs[j].lam - 1.0) for j in rows]
        res = _first_pass(*_indent_rows(lnr, kp[r], ki[r], lam[r], mu0, log_ki, expo, K), lnr)
        for j, v in zip(rows, res, strict=True):
            eps[j] = v
    out = []
    for j, (d, t) in enumerate(zip(designs, all_terms, strict=True)):
        # a row that had its first window and did not settle goes straight to
        # the full range (the first window would give what it gave here)
        w = omega[j] if omega[j] is not None else _choose_omega(
            d.kp, d.ki, d.lam, t, tried=arc_batched[j])
        e = eps[j] if eps[j] is not None else _choose_eps(
            d.kp, d.ki, d.lam, t, K, tried=indent_batched[j])
        out.append((w, e))
    return out


def _arc_rows(lnr, kp, ki, lam, c, tau, p, iD, cD, positive) -> tuple:
    """:func:`_arc_tests`, one row of ``lnr`` per design; terms of shape ``(nt, m, 1)``."""
    ln_gc = lam * np.log(kp + ki * np.exp(-lnr))
    e = np.log(c) - p * (np.log(tau) + lnr)
    emax = e.max(axis=0)
    bound = np.exp(ln_gc + emax + np.log(np.exp(e - emax).sum(axis=0)))
    ok_a = bound <= _ARC_MAGNITUDE
    tail_a = 1.0 - bound
    if not positive:
        return ok_a, np.zeros_like(ok_a), tail_a, np.zeros_like(tail_a)
    pD, tD = p[iD], tau[iD]
    others = np.arange(c.shape[0]) != iD
    r = np.zeros_like(lnr)
    if others.any():
        with np.errstate(over="ignore"):
            ln_r = (
                np.log(c[others] / np.abs(cD))
                + pD * np.log1p(tD * np.exp(lnr))
                - p[others] * (np.log(tau[others]) + lnr)
            )
            r = np.exp(ln_r).sum(axis=0)
    qgc = np.minimum(1.0, ki / kp * np.exp(-lnr))
    m = np.pi - (lam * np.arcsin(qgc) + pD * np.pi / 2 + np.arcsin(np.minimum(1.0, r)))
    ok_b = (r < 1.0) & (m >= _SECTOR_MARGIN)
    return ok_a, ok_b, tail_a, _sector_distance(m)


def _indent_rows(lnr, kp, ki, lam, mu0, log_ki, expo, K) -> tuple:
    """:func:`_indent_tests`, one row of ``lnr`` per design."""
    eps = np.exp(lnr)
    mu = mu0 * eps
    z = kp / ki * eps
    with np.errstate(over="ignore", under="ignore"):
        ln_c_over = lam * (log_ki - lnr) + math.log(abs(K))
        # a Python-float exponent per row, as in _indent_tests (numpy's power
        # takes shortcuts for some scalar exponents)
        pw = np.stack([(1.0 + z[j]) ** x for j, x in enumerate(expo)])
        eta = np.exp(-ln_c_over) + lam * z * pw * (1.0 + mu) + mu
        tail_a = 0.75 * np.exp(np.minimum(ln_c_over, 690.0))
    ok_a = eta <= 0.25
    if K <= 0.0:
        return ok_a, np.zeros_like(ok_a), tail_a, np.zeros_like(tail_a)
    m = np.pi - (lam * np.pi / 2 + np.arcsin(np.minimum(1.0, mu)))
    ok_b = (mu < 1.0) & (m >= _SECTOR_MARGIN)
    return ok_a, ok_b, tail_a, _sector_distance(m)


def _wrap(a: NDArray) -> NDArray:
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def _brackets(f: NDArray, mask: NDArray | None = None) -> NDArray:
    """Indices ``k`` where ``f`` changes sign between samples ``k`` and ``k+1``."""
    k = np.nonzero((f[:-1] > 0) != (f[1:] > 0))[0]
    if mask is not None:
        k = k[mask[k] | mask[k + 1]]
    return k


def _refine_roots(fun, xa: NDArray, xb: NDArray, fa: NDArray, fb: NDArray, iters: int) -> NDArray:
    """Vectorised Illinois (regula falsi) iterations on sign-change brackets."""
    side = np.zeros(xa.shape, dtype=int)
    for _ in range(iters):
        xm = xb - fb * (xb - xa) / (fb - fa)
        fm = fun(xm)
        left = (fm > 0) == (fa > 0)  # root lies in [xm, xb]
        # Illinois: halve the stale end's value so both ends keep moving
        fb = np.where(left & (side == 1), fb / 2, fb)
        fa = np.where(~left & (side == -1), fa / 2, fa)
        xa, fa = np.where(left, xm, xa), np.where(left, fm, fa)
        xb, fb = np.where(left, xb, xm), np.where(left, fb, fm)
        side = np.where(left, 1, -1)
    return xb - fb * (xb - xa) / (fb - fa)


_Args = tuple  # positional arguments of check_stability


def _parse_design(args: _Args, plant: Plant | None, model: Plant | None):
    """``(design, plant, model)`` from either calling form of :func:`check_stability`."""
    if args and isinstance(args[0], Design):
        design, rest = args[0], list(args[1:])
    else:
        if len(args) < 4:
            raise ValueError(
                "check_stability takes a Design, or kp, ki, lam, chi, then plant and model"
            )
        design, rest = Design(*args[:4]), list(args[4:])
    if len(rest) > 2:
        raise ValueError(f"check_stability got {len(rest)} positional arguments after the "
                         "design; expected at most plant and model")
    if rest and plant is not None:
        raise ValueError("plant given both by position and by keyword")
    if len(rest) == 2 and model is not None:
        raise ValueError("model given both by position and by keyword")
    plant = rest[0] if rest else plant
    model = rest[1] if len(rest) == 2 else model
    if not isinstance(plant, Plant):
        raise ValueError(f"plant must be a fosp_utils.models.Plant, got {type(plant).__name__}")
    if model is not None and not isinstance(model, Plant):
        raise ValueError(f"model must be a Plant or None, got {type(model).__name__}")
    model = plant if model is None else model
    design.check_chi(model)
    return design, plant, model


class _Options(NamedTuple):
    marginal_tol: float
    points_per_decade: float
    max_step: float
    agree_tol: float
    max_refine: int
    refine_margins: bool


def _check_options(marginal_tol, points_per_decade, max_step, agree_tol, max_refine,
                   refine_margins) -> _Options:
    tol = check_real("marginal_tol", marginal_tol)
    if tol < 0.0:
        raise ValueError(f"marginal_tol must be >= 0 (allowed range [0, inf)), got {tol!r}")
    if isinstance(max_refine, bool) or not isinstance(max_refine, int | np.integer) \
            or max_refine < 1:
        raise ValueError(f"max_refine must be an integer >= 1, got {max_refine!r}")
    if not isinstance(refine_margins, bool | np.bool_):
        raise ValueError(f"refine_margins must be True or False, got {refine_margins!r}")
    return _Options(tol, check_positive("points_per_decade", points_per_decade),
                    check_positive("max_step", max_step), check_positive("agree_tol", agree_tol),
                    int(max_refine), bool(refine_margins))


def _winding(x: NDArray, L: NDArray, rate: NDArray, K: float, lam: float,
             eps_mag: bool, omega_mag: bool) -> tuple[float, bool]:
    """Zero count before rounding, and whether both end checks held."""
    D = 1.0 + L
    obs = np.angle(D[1:] * np.conj(D[:-1]))
    pred = 0.5 * np.diff(x) * (rate[1:] + rate[:-1])
    # branch of each step chosen by the rate; a no-op on intervals that passed
    steps = obs + 2.0 * np.pi * np.round((pred - obs) / (2.0 * np.pi))
    phi_plus = float(steps.sum())
    arg_c = 0.0 if K > 0 else np.pi
    arg_eps = float(np.angle(D[0]))
    if eps_mag:
        a_eps = (arg_c - lam * np.pi / 2) + float(_wrap(arg_eps - (arg_c - lam * np.pi / 2)))
        # |eta| <= 1/4 bounds the phase offset by asin(1/4)
        end_ok = abs(a_eps - (arg_c - lam * np.pi / 2)) <= math.asin(0.25) + 1e-9
    else:
        a_eps, end_ok = arg_eps, abs(float(np.angle(L[0]))) < np.pi
    arg_omega = float(np.angle(D[-1]))
    if omega_mag:
        end_ok &= abs(D[-1] - 1.0) <= _ARC_MAGNITUDE * (1 + 1e-9)
    else:
        end_ok &= abs(float(np.angle(L[-1]))) < np.pi
    return (arg_omega - (a_eps + phi_plus) + arg_c) / np.pi, bool(end_ok)


def check_stability(
    *args: Design | float | Plant | None,
    plant: Plant | None = None,
    model: Plant | None = None,
    marginal_tol: float = 1e-6,
    points_per_decade: float = 4.0,
    max_step: float = 0.5,
    agree_tol: float = 0.1,
    max_refine: int = 40,
    refine_margins: bool = True,
) -> StabilityResult:
    """Decide closed-loop stability of the exact irrational loop of Fig. 1.

    Called as ``check_stability(design, plant, model=None, ...)`` or, in the
    older form, ``check_stability(kp, ki, lam, chi, plant, model=None, ...)``.

    The zeros of ``Delta = 1 + Gc (G + G3)`` in the closed right half plane
    are counted by the argument principle along the imaginary axis, indented
    at ``s = 0`` and closed by a large arc. The formula and the bounds that
    fix the band ``[eps, Omega]`` are in the module docstring.

    Parameters
    ----------
    design : Design
        ``(kp, ki, lam, chi)``; or the four numbers in its place: ``kp > 0``,
        ``ki > 0`` in 1/s, ``lam`` in (0, 2), ``chi`` in (0, model.n].
    plant : Plant
        Real plant ``K / (T s + 1)**n``.
    model : Plant or None
        Predictor model ``(Km, Tm, nm)``; None means a perfect model.
    marginal_tol : float
        A closest approach ``min |Delta(i omega)| <= marginal_tol`` counts as
        marginal, hence not stable (dimensionless).
    points_per_decade : float
        Density of the initial log-spaced grid.
    max_step : float
        Largest rate-predicted phase step (rad) allowed per interval.
    agree_tol : float
        Largest allowed difference (rad) between the predicted and the
        observed wrapped phase step.
    max_refine : int
        Maximum number of bisection rounds.
    refine_margins : bool
        Refine the crossover frequencies and the closest approach by three
        regula-falsi steps (accurate to ~1e-8). With False, the nearest
        samples are reported. That is about 40% faster, and enough for
        ``stable``; ``rhp_zeros`` is unaffected.

    Returns
    -------
    StabilityResult

    Raises
    ------
    ValueError
        If a parameter is out of range, not finite or of the wrong type
        (``plant`` not a :class:`~fosp_utils.models.Plant`, for example), with
        a message naming it.

    Examples
    --------
    >>> from fosp_utils.models import Design, Plant
    >>> r = check_stability(Design(5.0, 0.5, 1.9, 1.9), Plant(1.0, 20.0, 4.0))
    >>> r.stable, r.rhp_zeros
    (False, 2)
    >>> check_stability(0.7, 0.7 / 54, 1.0, 1.0, Plant()).stable
    True
    """
    d, plant, model = _parse_design(args, plant, model)
    return check_stability_batch(
        [d], plant, model, marginal_tol=marginal_tol, points_per_decade=points_per_decade,
        max_step=max_step, agree_tol=agree_tol, max_refine=max_refine,
        refine_margins=refine_margins,
    )[0]


def _features(L: NDArray, dlog: NDArray) -> NDArray:
    """Rows whose sign changes mark gain crossovers, axis crossings and minima of ``|Delta|``."""
    with np.errstate(divide="ignore"):
        return np.stack([np.log(np.abs(L)), L.imag / np.abs(L), dlog.real])


def _select(
    row: NDArray, xr: NDArray, Lr: NDArray, d_min: float, w_min: float
) -> tuple[float, float, float, float, float, float]:
    """Pick the reported margins among several crossings (python-control's rules)."""
    nan = float("nan")
    pm = wgc = gm = wpc = nan
    g = row == 0
    if g.any():
        pms = np.degrees(np.angle(-Lr[g]))
        j = int(np.argmin(np.abs(pms)))
        pm, wgc = float(pms[j]), float(np.exp(xr[g][j]))
    p = (row == 1) & (Lr.real < 0)
    if p.any():
        gms = 1.0 / np.abs(Lr[p])
        j = int(np.argmin(np.abs(np.log(gms))))
        gm, wpc = float(gms[j]), float(np.exp(xr[p][j]))
    m = row == 2
    if m.any():
        dr = np.abs(1.0 + Lr[m])
        j = int(np.argmin(dr))
        if dr[j] < d_min:
            d_min, w_min = float(dr[j]), float(np.exp(xr[m][j]))
    return pm, wgc, gm, wpc, d_min, w_min


# --------------------------------------------------------------------------- batch


class _BatchLoop:
    """``L`` and ``d log Delta / d x`` on ``s = i exp(x)``, many designs at once.

    Sample ``j`` belongs to design ``seg[j]``. Every operation is elementwise,
    so a sample's value does not depend on the other samples or designs. The
    designs' lag terms are padded to a common count with zero terms
    ``0 (s + 1)**-1``, which add exact zeros at the end of each sum.
    """

    def __init__(self, kp: NDArray, ki: NDArray, lam: NDArray, terms: list[list]) -> None:
        self.kp, self.ki, self.lam = kp, ki, lam
        nt = max(len(t) for t in terms)
        pad = [list(t) + [(0.0, 1.0, 1.0)] * (nt - len(t)) for t in terms]
        self.c = np.array([[t[i][0] for t in pad] for i in range(nt)])
        self.tau = np.array([[t[i][1] for t in pad] for i in range(nt)])
        self.p = np.array([[t[i][2] for t in pad] for i in range(nt)])

    def __call__(self, x: NDArray[np.float64], seg: NDArray) -> tuple[NDArray, NDArray]:
        if self.kp.size == 1:
            # one design: broadcasting gives the same elementwise operations
            kp, ki, lam, c, tau, p = self.kp, self.ki, self.lam, self.c, self.tau, self.p
        else:
            kp, ki, lam = self.kp[seg], self.ki[seg], self.lam[seg]
            c, tau, p = self.c[:, seg], self.tau[:, seg], self.p[:, seg]
        s = 1j * np.exp(x)
        q = ki + kp * s
        gc = np.exp(lam * np.log(kp + ki / s))
        ts = tau * s
        terms = c * np.exp(-p * np.log1p(ts))
        h = terms.sum(axis=0)
        sh1 = (-p * ts / (1.0 + ts) * terms).sum(axis=0)
        L = gc * h
        s_dlog_gc = -lam * ki / q
        # Named, not a temporary: numpy reuses a large temporary right operand
        # in place with the operands swapped, and its complex product (fused
        # multiply-add) is not bitwise commutative, so results would depend on
        # the batch size.
        num = sh1 + h * s_dlog_gc
        return L, gc * num / (1.0 + L)


def _starts(seg: NDArray, m: int) -> NDArray:
    """Start index of each design's run in a ``seg`` array sorted by design (length m + 1)."""
    return np.searchsorted(seg, np.arange(m + 1))


def _sample_phase_batch(loop: _BatchLoop, x0: NDArray, x1: NDArray, opt: _Options) -> tuple:
    """Log-spaced samples of ``Delta(i omega)`` on ``[x0, x1]`` of every design, bisected
    until the phase is unambiguous (module docstring, "Phase unwrapping").

    A design whose intervals all pass (or cannot be bisected) gets no new
    samples, so its samples, its number of rounds and its verdict do not
    depend on the other designs.

    Returns ``(x, seg, L, dlog, rate, n_eval, converged)``, the first five
    concatenated design by design.
    """
    m = x0.size
    h0 = _LN10 / opt.points_per_decade
    xs = [np.linspace(a, b, max(9, math.ceil((b - a) / h0) + 1))
          for a, b in zip(x0.tolist(), x1.tolist(), strict=True)]
    n_eval = np.array([v.size for v in xs])
    x = np.concatenate(xs)
    seg = np.repeat(np.arange(m), n_eval)
    L, dlog = loop(x, seg)
    rate = dlog.imag
    active = np.ones(m, dtype=bool)
    converged = np.zeros(m, dtype=bool)
    for _ in range(opt.max_refine):
        D = 1.0 + L
        conj = np.conj(D[:-1])  # named: see _BatchLoop
        obs = np.angle(D[1:] * conj)
        h = np.diff(x)
        pred = 0.5 * h * (rate[1:] + rate[:-1])
        bad = (np.maximum(np.abs(rate[1:]), np.abs(rate[:-1])) * h > opt.max_step) | (
            np.abs(_wrap(obs - pred)) > opt.agree_tol
        )
        bad &= seg[1:] == seg[:-1]  # not the gap between two designs
        resolvable = h > 1e-13 * np.maximum(1.0, np.abs(x[:-1]))
        split = bad & resolvable
        has_bad = np.zeros(m, dtype=bool)
        has_bad[seg[:-1][bad]] = True
        has_split = np.zeros(m, dtype=bool)
        has_split[seg[:-1][split]] = True
        done = active & ~has_split
        converged[done] = ~has_bad[done]
        active &= has_split
        if not active.any():
            break
        idx = np.nonzero(split)[0]
        xm = 0.5 * (x[idx] + x[idx + 1])
        sm = seg[idx]
        Lm, dm = loop(xm, sm)
        n_eval += np.bincount(sm, minlength=m)
        x = np.insert(x, idx + 1, xm)
        seg = np.insert(seg, idx + 1, sm)
        L = np.insert(L, idx + 1, Lm)
        rate = np.insert(rate, idx + 1, dm.imag)
        dlog = np.insert(dlog, idx + 1, dm)
    return x, seg, L, dlog, rate, n_eval, converged


def _refine_features_batch(
    loop: _BatchLoop, x: NDArray, seg: NDArray, L: NDArray, dlog: NDArray, m: int, iters: int
) -> list[tuple[float, float, float, float, float, float]]:
    """Margins and the closest approach of every design, all crossings refined in one batch.

    Returns one ``(pm_deg, omega_gc, gm, omega_pc, min_abs_delta, omega_min)``
    per design. The margins follow python-control's rules for several crossings.
    """
    f = _features(L, dlog)
    up = f[:, 1:] > 0
    change = up != (f[:, :-1] > 0)
    change[1] &= (L.real[:-1] < 0) | (L.real[1:] < 0)
    change[2] &= up[2]
    change &= seg[1:] == seg[:-1]
    row, k = np.nonzero(change)
    sk = seg[k]
    if iters == 0 or k.size == 0:
        near = np.abs(f[row, k]) <= np.abs(f[row, k + 1])
        kk = np.where(near, k, k + 1)
        xr, Lr = x[kk], L[kk]
    else:
        pick = np.arange(k.size)

        def fun(v: NDArray) -> NDArray:
            return _features(*loop(v, sk))[row, pick]

        xr = _refine_roots(fun, x[k], x[k + 1], f[row, k], f[row, k + 1], iters)
        Lr, _ = loop(xr, sk)
    # group the crossings by design, keeping their order within a design
    order = np.argsort(sk, kind="stable")
    row, xr, Lr, sk = row[order], xr[order], Lr[order], sk[order]
    cb = _starts(sk, m)
    cs = _starts(seg, m)
    absd = np.abs(1.0 + L)
    out = []
    for j in range(m):
        a, b = cs[j], cs[j + 1]
        best = int(np.argmin(absd[a:b]))
        d_min, w_min = float(absd[a + best]), float(np.exp(x[a + best]))
        p, q = cb[j], cb[j + 1]
        out.append(_select(row[p:q], xr[p:q], Lr[p:q], d_min, w_min))
    return out


def check_stability_batch(
    designs: Sequence[Design],
    plant: Plant,
    model: Plant | None = None,
    *,
    marginal_tol: float = 1e-6,
    points_per_decade: float = 4.0,
    max_step: float = 0.5,
    agree_tol: float = 0.1,
    max_refine: int = 40,
    refine_margins: bool = True,
) -> list[StabilityResult]:
    """:func:`check_stability` of many designs on one plant and model, in order.

    The designs' frequency samples are bisected together, and their
    crossings refined together, so the cost of numpy's per-call overhead is
    shared by the population. Each result equals ``check_stability(design,
    plant, model, ...)`` bit for bit: the batched arithmetic is elementwise,
    and every reduction runs over one design's samples.

    Parameters
    ----------
    designs : sequence of Design
        The designs; each ``chi`` must lie in ``(0, model.n]``.
    plant, model, marginal_tol, points_per_decade, max_step, agree_tol, max_refine, refine_margins
        As in :func:`check_stability`.

    Returns
    -------
    list of StabilityResult

    Raises
    ------
    ValueError
        Bad input; for a design, naming its index and the parameter.

    Examples
    --------
    >>> rs = check_stability_batch([Design(5.0, 0.5, 1.9, 1.9),
    ...                             Design(0.7, 0.7 / 54, 1.0, 1.0)], Plant(1.0, 20.0, 4.0))
    >>> [(r.stable, r.rhp_zeros) for r in rs]
    [(False, 2), (True, 0)]
    """
    if not isinstance(plant, Plant):
        raise ValueError(f"plant must be a fosp_utils.models.Plant, got {type(plant).__name__}")
    if model is not None and not isinstance(model, Plant):
        raise ValueError(f"model must be a Plant or None, got {type(model).__name__}")
    model = plant if model is None else model
    opt = _check_options(marginal_tol, points_per_decade, max_step, agree_tol, max_refine,
                         refine_margins)
    for i, d in enumerate(designs):
        if not isinstance(d, Design):
            raise ValueError(f"designs[{i}] must be a fosp_utils.models.Design, "
                             f"got {type(d).__name__}")
        try:
            d.check_chi(model)
        except ValueError as e:
            raise ValueError(f"designs[{i}]: {e}") from None
    m = len(designs)
    if m == 0:
        return []
    K = plant.K
    all_terms = [lag_terms(plant, model, d.chi) for d in designs]
    bands = []
    for (omega, omega_mag, tail_hi), (eps, eps_mag, tail_lo) in _choose_bands(
            designs, all_terms, K):
        eps = min(eps, omega / 10.0)  # any smaller eps is valid too
        bands.append((eps, omega, eps_mag, omega_mag, tail_lo, tail_hi))
    kp = np.array([d.kp for d in designs])
    ki = np.array([d.ki for d in designs])
    lam = np.array([d.lam for d in designs])
    loop = _BatchLoop(kp, ki, lam, all_terms)
    x0 = np.array([math.log(b[0]) for b in bands])
    x1 = np.array([math.log(b[1]) for b in bands])
    x, seg, L, dlog, rate, n_eval, conv = _sample_phase_batch(loop, x0, x1, opt)
    feats = _refine_features_batch(loop, x, seg, L, dlog, m,
                                   iters=3 if opt.refine_margins else 0)
    cs = _starts(seg, m)
    out = []
    for j, d in enumerate(designs):
        eps, omega, eps_mag, omega_mag, tail_lo, tail_hi = bands[j]
        a, b = cs[j], cs[j + 1]
        winding, end_ok = _winding(x[a:b], L[a:b], rate[a:b], K, d.lam, eps_mag, omega_mag)
        rhp = int(round(winding))
        converged = bool(conv[j]) and end_ok and abs(winding - rhp) < 1e-6
        pm, wgc, gm, wpc, d_min, w_min = feats[j]
        min_abs = float(min(d_min, tail_lo, tail_hi))
        marginal = min_abs <= opt.marginal_tol
        out.append(StabilityResult(
            stable=bool(rhp == 0 and not marginal and converged),
            rhp_zeros=rhp,
            min_abs_delta=min_abs,
            omega_min_delta=w_min,
            phase_margin_deg=pm,
            omega_gc=wgc,
            gain_margin=gm,
            omega_pc=wpc,
            marginal=bool(marginal),
            converged=bool(converged),
            winding=float(winding),
            eps=eps,
            omega_max=omega,
            n_eval=int(n_eval[j]),
        ))
    return out


# ------------------------------------------------------------ public helper


class PhaseSamples(NamedTuple):
    """Outcome of :func:`unwrap_phase`.

    Attributes
    ----------
    omega : ndarray
        Sample frequencies in rad/s, increasing.
    delta : ndarray
        The function's values there.
    phase : ndarray
        Continuous phase of ``delta`` in rad, starting at ``angle(delta[0])``.
    converged : bool
        Every interval passed the unwrapping test.
    n_eval : int
        Number of frequencies at which the function was evaluated.
    """

    omega: NDArray[np.float64]
    delta: NDArray[np.complex128]
    phase: NDArray[np.float64]
    converged: bool
    n_eval: int


def unwrap_phase(
    fun,
    omega_min: float,
    omega_max: float,
    *,
    points_per_decade: float = 4.0,
    max_step: float = 0.5,
    agree_tol: float = 0.1,
    max_refine: int = 40,
) -> PhaseSamples:
    r"""Continuous phase of ``Delta(i omega)`` on ``[omega_min, omega_max]``, sampled adaptively.

    The same bisection as :func:`check_stability` ("Phase unwrapping" in the
    module docstring): start from log-spaced samples, and bisect every interval
    whose phase step, predicted by the trapezoidal rule on the phase rate, is
    larger than ``max_step`` or differs from the observed wrapped step by more
    than ``agree_tol``. The rate then picks the branch of each step.

    Parameters
    ----------
    fun : callable
        ``fun(s) -> (delta, s_dlog)`` for an array of points ``s = i omega``:
        the values ``Delta(s)`` and the log-derivatives ``s Delta'(s) / Delta(s)``
        (whose imaginary part is the phase rate ``d arg Delta / d ln omega``).
    omega_min, omega_max : float
        Band in rad/s, ``0 < omega_min < omega_max``.
    points_per_decade, max_step, agree_tol, max_refine
        As in :func:`check_stability`.

    Returns
    -------
    PhaseSamples

    Examples
    --------
    >>> import numpy as np
    >>> r = unwrap_phase(lambda s: (1.0 + 1.0 / s, -1.0 / (s + 1.0)), 1e-4, 1e4)
    >>> round(float(r.phase[-1] - r.phase[0]) / np.pi, 3)  # from -pi/2 to 0
    0.5
    """
    w0 = check_positive("omega_min", omega_min)
    w1 = check_positive("omega_max", omega_max)
    if not w1 > w0:
        raise ValueError(f"omega_max must be > omega_min = {w0!r}, got {w1!r}")
    opt = _check_options(0.0, points_per_decade, max_step, agree_tol, max_refine, True)

    def loop(x: NDArray, _seg: NDArray) -> tuple[NDArray, NDArray]:
        d, dlog = fun(1j * np.exp(x))
        return np.asarray(d, dtype=complex) - 1.0, np.asarray(dlog, dtype=complex)

    x, _seg, L, _dlog, rate, n_eval, converged = _sample_phase_batch(
        loop, np.array([math.log(w0)]), np.array([math.log(w1)]), opt)
    n_eval, converged = n_eval[0], converged[0]
    D = 1.0 + L
    obs = np.angle(D[1:] * np.conj(D[:-1]))
    pred = 0.5 * np.diff(x) * (rate[1:] + rate[:-1])
    steps = obs + 2.0 * np.pi * np.round((pred - obs) / (2.0 * np.pi))
    phase = np.concatenate([[float(np.angle(D[0]))], float(np.angle(D[0])) + np.cumsum(steps)])
    return PhaseSamples(np.exp(x), D, phase, bool(converged), int(n_eval))
