"""Tests of fosp_utils.stability against oracles that share no code with it.

* Routh-Hurwitz (implemented here) and numpy roots, for the integer PI loop.
* The phase bound ``|arg L| < (lam + chi) pi/2``, which makes every
  perfect-model loop with ``lam + chi <= 2`` stable.
* mpmath: the contour integral of ``Delta'/Delta`` around a right-half-plane
  rectangle, and ``findroot`` from a grid of starting points.
* A brute-force winding count on a densely sampled indented D-contour. It
  evaluates ``Delta`` with :func:`fosp_utils.models.loop_responses`, not with
  the module's own lag-term expansion.
"""

from __future__ import annotations

import math

import control
import mpmath
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fosp_utils.models import Design, Plant, loop_responses
from fosp_utils.stability import (
    StabilityResult,
    _Loop,
    check_stability,
    check_stability_batch,
    lag_terms,
)

PAPER = Plant(1.0, 20.0, 4.0)


# ---------------------------------------------------------------- oracles --


def routh_rhp_count(coeffs: np.ndarray) -> int | None:
    """Sign changes in the first column of the Routh array (descending coeffs).

    Returns None when a zero pivot appears, i.e. a (near-)marginal polynomial
    that the plain array cannot classify.
    """
    a = np.asarray(coeffs, dtype=float)
    n = a.size - 1
    width = n // 2 + 2
    rows = [np.zeros(width), np.zeros(width)]
    rows[0][: a[0::2].size] = a[0::2]
    rows[1][: a[1::2].size] = a[1::2]
    if rows[1][0] == 0.0:
        return None
    for _ in range(n - 1):
        r1, r2 = rows[-2], rows[-1]
        new = np.zeros(width)
        num = r2[0] * r1[1:] - r1[0] * r2[1:]
        new[:-1] = num / r2[0]
        # a pivot lost to cancellation is a zero pivot: (near-)marginal
        scale = (abs(r2[0] * r1[1]) + abs(r1[0] * r2[1])) / abs(r2[0])
        if abs(new[0]) <= 1e-9 * scale:
            return None
        rows.append(new)
    first = np.array([r[0] for r in rows])
    return int(np.sum(np.sign(first[:-1]) != np.sign(first[1:])))


def pi_char_poly(K: float, T: float, n: int, kp: float, ki: float) -> np.ndarray:
    """Descending coefficients of ``s (T s + 1)**n + K (kp s + ki)``."""
    p = np.polynomial.Polynomial([0.0, 1.0]) * np.polynomial.Polynomial([1.0, T]) ** n
    p = p + np.polynomial.Polynomial([K * ki, K * kp])
    return p.coef[::-1]


def mp_delta(kp, ki, lam, chi, plant, model):
    """``Delta`` and ``Delta'`` in mpmath, written from the block diagram."""
    kp, ki, lam, chi = (mpmath.mpf(v) for v in (kp, ki, lam, chi))
    K, T, n = (mpmath.mpf(v) for v in (plant.K, plant.T, plant.n))
    Km, Tm, nm = (mpmath.mpf(v) for v in (model.K, model.T, model.n))

    def f(s):
        gc = (kp + ki / s) ** lam
        g = K * (T * s + 1) ** (-n)
        gp1 = Km * (Tm * s + 1) ** (-chi)
        gp2 = (Tm * s + 1) ** (chi - nm)
        return 1 + gc * (g + gp1 * (1 - gp2))

    def df(s):
        base = kp + ki / s
        gc = base**lam
        dgc = lam * base ** (lam - 1) * (-ki / s**2)
        h = K * (T * s + 1) ** (-n) + Km * (Tm * s + 1) ** (-chi) - Km * (Tm * s + 1) ** (-nm)
        dh = (
            -n * T * K * (T * s + 1) ** (-n - 1)
            - chi * Tm * Km * (Tm * s + 1) ** (-chi - 1)
            + nm * Tm * Km * (Tm * s + 1) ** (-nm - 1)
        )
        return dgc * h + gc * dh

    return f, df


def crude_zero_radius(kp, ki, lam, chi, plant, model) -> float:
    """A radius beyond which ``|L| < 1/2`` on Re s >= 0 (so no zeros there)."""
    terms = [(plant.K, plant.T, plant.n), (model.K, model.T, chi), (model.K, model.T, model.n)]
    R = 1e-3
    while True:
        bound = (kp + ki / R) ** lam * sum(abs(c) * (t * R) ** -p for c, t, p in terms)
        if bound < 0.5:
            return R
        R *= 1.5


def mp_contour_count(kp, ki, lam, chi, plant, model=None, a=1e-6) -> tuple[float, float]:
    """``(1/2 pi i) * contour integral of Delta'/Delta`` on ``[a, R] x [-R, R]``.

    Returns the estimate (an integer up to quadrature error) and the sum of
    mpmath's error estimates.
    """
    model = plant if model is None else model
    f, df = mp_delta(kp, ki, lam, chi, plant, model)
    R = mpmath.mpf(crude_zero_radius(kp, ki, lam, chi, plant, model))
    a = mpmath.mpf(a)

    def g(s):
        return df(s) / f(s)

    # the left edge passes s = 0, where Delta'/Delta ~ -lam/s, at distance a
    ys = [R * 10.0**-k for k in range(0, 9)] + [0]
    cuts = [-y for y in ys] + ys[::-1][1:]
    pieces = [
        mpmath.quad(lambda x: g(mpmath.mpc(x, -R)), [a, R], error=True),
        mpmath.quad(lambda y: 1j * g(mpmath.mpc(R, y)), [-R, 0, R], error=True),
        mpmath.quad(lambda x: -g(mpmath.mpc(x, R)), [a, R], error=True),
        mpmath.quad(lambda y: -1j * g(mpmath.mpc(a, y)), cuts, error=True),
    ]
    total = sum(v for v, _ in pieces) / (2j * mpmath.pi)
    err = sum(e for _, e in pieces) / (2 * mpmath.pi)
    return float(mpmath.re(total)), float(err + abs(mpmath.im(total)))


def mp_findroot_zeros(kp, ki, lam, chi, plant, model=None, grid=7) -> list[complex]:
    """Distinct zeros of ``Delta`` with Re s > 0 found by the secant method from a grid."""
    model = plant if model is None else model
    f, _ = mp_delta(kp, ki, lam, chi, plant, model)
    R = crude_zero_radius(kp, ki, lam, chi, plant, model)
    found: list[complex] = []
    for x in np.geomspace(R * 1e-4, R, grid):
        for y in np.linspace(-R, R, 2 * grid + 1):
            try:
                z = complex(mpmath.findroot(f, mpmath.mpc(x, y), maxsteps=50, verify=False))
            except (ValueError, ZeroDivisionError, OverflowError):
                continue
            if z.real > 1e-9 and abs(complex(f(z))) < 1e-9:
                if all(abs(z - w) > 1e-6 * max(1.0, abs(z)) for w in found):
                    found.append(z)
    return found


def brute_winding(kp, ki, lam, chi, plant, model=None, eps=1e-7, R=1e7, per_decade=20000):
    """Winding of Delta on a densely sampled indented D-contour, by np.unwrap."""
    w = np.geomspace(eps, R, int(per_decade * math.log10(R / eps)))
    th = np.linspace(np.pi / 2, -np.pi / 2, 4001)
    path = np.concatenate(
        [1j * w[::-1], eps * np.exp(1j * th[1:]), -1j * w[1:], R * np.exp(-1j * th[1:])]
    )
    d = loop_responses(path, kp, ki, lam, chi, plant, model).delta
    phase = np.unwrap(np.angle(d))
    assert np.max(np.abs(np.diff(phase))) < 0.5, "brute-force grid too coarse"
    assert np.max(np.abs(d[-4000:] - 1)) < 0.5  # big arc: Delta ~ 1
    return (phase[-1] - phase[0]) / (2 * np.pi)


# ---------------------------------------------------------------- tests ----


def test_result_type_and_paper_example():
    r = check_stability(5.0, 0.5, 1.9, 1.9, PAPER)
    assert isinstance(r, StabilityResult)
    assert r.rhp_zeros == 2 and not r.stable and r.converged
    assert abs(r.winding - 2) < 1e-9
    assert 0.0 < r.min_abs_delta < 1.0
    assert r.phase_margin_deg < 0  # unstable loop, negative phase margin


def test_loop_matches_models_module():
    # the lag-term expansion must reproduce loop_responses, for a mismatch too
    plant, model = Plant(1.3, 17.0, 4.5), Plant(1.0, 20.0, 4.0)
    x = np.linspace(-9, 5, 57)
    for m in (None, model):
        L, _ = _Loop(2.0, 0.3, 1.3, lag_terms(plant, m or plant, 0.7))(x)
        ref = loop_responses(1j * np.exp(x), 2.0, 0.3, 1.3, 0.7, plant, m).delta
        np.testing.assert_allclose(1 + L, ref, rtol=1e-12, atol=1e-14)


def test_lag_terms_merge_exactly():
    assert lag_terms(PAPER, PAPER, 0.6) == [(1.0, 20.0, 0.6)]
    # chi = nm: G3 = 0 whatever the model
    assert lag_terms(PAPER, Plant(3.0, 5.0, 2.0), 2.0) == [(1.0, 20.0, 4.0)]


def test_log_derivative_matches_finite_difference():
    loop = _Loop(3.0, 0.2, 1.7, lag_terms(Plant(1.0, 20.0, 4.5), PAPER, 1.4))
    x = np.linspace(-6, 2, 41)
    h = 1e-6
    Lp, _ = loop(x + h)
    Lm, _ = loop(x - h)
    fd = np.log((1 + Lp) / (1 + Lm)) / (2 * h)
    _, dlog = loop(x)
    np.testing.assert_allclose(dlog, fd, rtol=1e-6, atol=1e-8)


def _pi_cases(seed: int, count: int):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        n = int(rng.integers(3, 7))
        T = float(rng.choice([1.0, 20.0]))
        K = float(rng.choice([1.0, 2.5, -0.5]))
        kp = 10 ** rng.uniform(-2, 1.5) / abs(K)
        ki = 10 ** rng.uniform(-3, 0.5) / (abs(K) * T)
        yield n, T, K, kp, ki


def test_integer_pi_loop_against_routh_hurwitz_and_roots():
    seen = {"stable": 0, "unstable": 0}
    for n, T, K, kp, ki in _pi_cases(seed=20240611, count=400):
        coeffs = pi_char_poly(K, T, n, kp, ki)
        roots = np.roots(coeffs)
        if np.min(np.abs(roots.real)) < 1e-7 * np.max(np.abs(roots)):
            continue  # marginal to rounding: not a fair comparison
        routh = routh_rhp_count(coeffs)
        by_roots = int(np.sum(roots.real > 0))
        assert routh == by_roots
        plant = Plant(K, T, float(n))
        r = check_stability(kp, ki, 1.0, float(n), plant)
        assert r.rhp_zeros == by_roots, (n, T, K, kp, ki)
        assert r.stable == (by_roots == 0)
        # chi = nm with a different model: G3 = 0, so the same plain loop
        r2 = check_stability(kp, ki, 1.0, 2.0, plant, Plant(3.0, 5.0, 2.0))
        assert r2.rhp_zeros == by_roots
        seen["stable" if by_roots == 0 else "unstable"] += 1
    assert seen["stable"] > 50 and seen["unstable"] > 50


def test_marginal_pi_loop_is_not_stable():
    # s (s+1)^3 + kp s + ki: imaginary-axis roots at w^2 = (1+kp)/3 when
    # ki = (1+kp) - (1+kp)^2/9 (Routh boundary)
    plant, kp = Plant(1.0, 1.0, 3.0), 1.0
    ki_c = (1 + kp) - (1 + kp) ** 2 / 9
    r = check_stability(kp, ki_c, 1.0, 3.0, plant)
    assert r.marginal and not r.stable
    assert r.min_abs_delta < 1e-9
    assert r.omega_min_delta == pytest.approx(math.sqrt((1 + kp) / 3), rel=1e-6)
    assert check_stability(kp, 0.99 * ki_c, 1.0, 3.0, plant).stable
    assert check_stability(kp, 1.01 * ki_c, 1.0, 3.0, plant).rhp_zeros == 2


@settings(max_examples=150, deadline=None)
@given(
    kp=st.floats(-3, 3),
    ki=st.floats(-4, 2),
    lam=st.floats(0.01, 1.99),
    frac=st.floats(0.01, 1.0),
    T=st.floats(-1, 2),
    extra=st.floats(0.0, 6.0),
    K=st.floats(-2, 2),
)
def test_perfect_model_with_lam_plus_chi_at_most_2_is_stable(kp, ki, lam, frac, T, extra, K):
    chi = frac * (2.0 - lam)
    plant = Plant(10**K, 10**T, chi + extra)
    r = check_stability(10**kp, 10**ki, lam, chi, plant)
    assert r.rhp_zeros == 0 and r.converged
    assert r.stable == (r.min_abs_delta > 1e-6)


@pytest.mark.parametrize(
    "design, plant, model, expected",
    [
        ((5.0, 0.5, 1.9, 1.9), PAPER, None, 2),
        ((2.0, 0.3, 1.6, 1.8), PAPER, None, 2),
        ((5.0, 0.5, 1.9, 1.9), Plant(1.0, 20.0, 4.5), PAPER, 2),
    ],
)
def test_zero_count_against_mpmath_contour_integral(design, plant, model, expected):
    # the integral is integer-valued: an error well below 1/2 identifies it
    count, err = mp_contour_count(*design, plant, model)
    assert err < 0.05 and abs(count - expected) < 0.05
    assert check_stability(*design, plant, model).rhp_zeros == expected


@pytest.mark.parametrize(
    "design, plant, model",
    [
        ((5.0, 0.5, 1.9, 1.9), PAPER, None),
        ((2.0, 0.3, 1.6, 1.8), PAPER, None),
        ((5.0, 0.5, 1.9, 1.9), Plant(1.0, 20.0, 4.5), PAPER),
    ],
)
def test_zero_count_against_mpmath_findroot(design, plant, model):
    zeros = mp_findroot_zeros(*design, plant, model)
    r = check_stability(*design, plant, model)
    assert r.rhp_zeros == len(zeros) > 0
    # conjugate pairs: Delta is real on the real axis
    for z in zeros:
        assert any(abs(z.conjugate() - w) < 1e-6 * abs(z) for w in zeros)


@pytest.mark.parametrize(
    "design, plant",
    [
        ((0.295, 0.446, 1.112, 1.211), Plant(1.0, 20.0, 3.5)),  # unstable only by mismatch
        ((0.408, 0.0322, 1.747, 1.900), Plant(1.0, 20.0, 4.5)),  # idem
        ((5.0, 0.5, 1.9, 1.9), Plant(1.0, 20.0, 4.5)),
        ((0.7, 0.013, 1.0, 1.0), Plant(1.2, 25.0, 4.5)),
        ((1.0, 0.05, 1.3, 1.5), Plant(0.8, 15.0, 3.7)),
    ],
)
def test_model_mismatch_against_brute_force_winding(design, plant):
    mismatched = check_stability(*design, plant, PAPER)
    perfect = check_stability(*design, PAPER)
    assert mismatched.converged
    brute = brute_winding(*design, plant, PAPER)
    assert abs(brute - round(brute)) < 1e-6
    assert mismatched.rhp_zeros == round(brute)
    assert perfect.rhp_zeros == round(brute_winding(*design, PAPER))


def test_margins_agree_with_python_control_for_a_rational_loop():
    kp, ki, plant = 0.7, 0.7 / 54, Plant(1.0, 20.0, 4.0)
    r = check_stability(kp, ki, 1.0, 4.0, plant)
    s = control.tf("s")
    L = (kp + ki / s) / (20 * s + 1) ** 4
    gm, pm, sm, wpc, wgc, wsm = control.stability_margins(L)
    assert r.min_abs_delta == pytest.approx(sm, rel=1e-6)
    assert r.omega_min_delta == pytest.approx(wsm, rel=1e-3)
    assert r.gain_margin == pytest.approx(gm, rel=1e-3)
    assert r.phase_margin_deg == pytest.approx(pm, abs=0.05)
    assert r.omega_gc == pytest.approx(wgc, rel=1e-3)
    assert r.omega_pc == pytest.approx(wpc, rel=1e-3)


def test_tiny_orders_are_handled_by_the_sector_bounds():
    # |L| decays like omega**-0.01: a magnitude bound alone would need
    # Omega far beyond the float range
    r = check_stability(20.0, 2.0, 0.01, 0.01, PAPER)
    assert r.stable and r.converged and math.isfinite(r.omega_max)
    r = check_stability(20.0, 2.0, 1.99, 0.02, PAPER)
    assert r.stable and r.converged


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"kp": 0.0}, "kp"),
        ({"kp": -1.0}, "kp"),
        ({"kp": float("nan")}, "kp"),
        ({"ki": 0.0}, "ki"),
        ({"ki": float("inf")}, "ki"),
        ({"lam": 0.0}, "lam"),
        ({"lam": 2.0}, "lam"),
        ({"lam": float("nan")}, "lam"),
        ({"chi": 0.0}, "chi"),
        ({"chi": 4.5}, "chi"),  # above the model order nm = 4
        ({"chi": float("-inf")}, "chi"),
    ],
)
def test_bad_input_names_the_parameter(kwargs, name):
    args = {"kp": 1.0, "ki": 0.1, "lam": 1.0, "chi": 1.0} | kwargs
    with pytest.raises(ValueError, match=name):
        check_stability(args["kp"], args["ki"], args["lam"], args["chi"], PAPER)


def test_bad_plant_and_options():
    with pytest.raises(ValueError, match="T"):
        check_stability(1.0, 0.1, 1.0, 1.0, Plant(1.0, -1.0, 4.0))
    with pytest.raises(ValueError, match="^plant must"):
        check_stability(1.0, 0.1, 1.0, 1.0, (1.0, 20.0, 4.0))
    with pytest.raises(ValueError, match="marginal_tol"):
        check_stability(1.0, 0.1, 1.0, 1.0, PAPER, marginal_tol=-1.0)
    # chi is checked against the model's order, not the plant's
    with pytest.raises(ValueError, match="chi"):
        check_stability(1.0, 0.1, 1.0, 3.5, PAPER, Plant(1.0, 20.0, 3.0))


def test_design_form_equals_the_positional_form():
    from fosp_utils.models import Design

    for design, model in [((5.0, 0.5, 1.9, 1.9), None), ((1.0, 0.05, 1.1, 0.8), PAPER)]:
        plant = PAPER if model is None else Plant(1.2, 22.0, 4.4)
        old = repr(check_stability(*design, plant, model))  # repr: NaN margins compare equal
        assert repr(check_stability(Design(*design), plant, model)) == old
        assert repr(check_stability(Design(*design), plant=plant, model=model)) == old


@pytest.mark.parametrize(
    "kwargs, name",
    [({"points_per_decade": 0.0}, "points_per_decade"), ({"max_step": -1.0}, "max_step"),
     ({"agree_tol": float("nan")}, "agree_tol"), ({"max_refine": 2.5}, "max_refine"),
     ({"max_refine": True}, "max_refine"), ({"refine_margins": 1}, "refine_margins"),
     ({"marginal_tol": None}, "marginal_tol")],
)
def test_bad_options_name_the_parameter(kwargs, name):
    with pytest.raises(ValueError, match=rf"^{name} must"):
        check_stability(1.0, 0.1, 1.0, 1.0, PAPER, **kwargs)


def test_bad_call_forms_are_refused():
    from fosp_utils.models import Design

    with pytest.raises(ValueError, match="^plant must"):
        check_stability(Design(1.0, 0.1, 1.0, 1.0))
    with pytest.raises(ValueError, match="takes a Design"):
        check_stability(1.0, 0.1, 1.0)
    with pytest.raises(ValueError, match="^model must"):
        check_stability(Design(1.0, 0.1, 1.0, 1.0), PAPER, "model")


# ------------------------------------------------------------ the batch ---


def _identical(a: StabilityResult, b: StabilityResult) -> bool:
    """Field by field, bit for bit (NaN equal to NaN)."""
    return all(x == y or (isinstance(x, float) and math.isnan(x) and math.isnan(y))
               for x, y in zip(a, b, strict=True))


def _population(n, seed, chis):
    rng = np.random.default_rng(seed)
    return [Design(float(kp), float(ki), float(lam), float(chi)) for kp, ki, lam, chi in zip(
        rng.uniform(0.01, 20, n), rng.uniform(0.001, 2, n), rng.uniform(0.01, 1.99, n),
        rng.choice(chis, n), strict=True)]


@pytest.mark.parametrize("plant, model, chis, seed", [
    (PAPER, None, np.round(np.arange(0.2, 1.81, 0.2), 1), 1),
    (PAPER, None, [0.05, 1.0, 4.0], 2),  # 4.0 = n: a single merged term (K, T, n)
    (Plant(1.2, 22.0, 4.4), PAPER, [0.3, 1.1, 2.5, 4.0], 3),  # mismatch; 4.0 = nm merges
    (Plant(-0.8, 15.0, 3.0), Plant(-1.0, 15.0, 3.0), [0.5, 1.5, 3.0], 4),  # K < 0
])
@pytest.mark.slow
def test_batch_equals_check_stability_design_by_design(plant, model, chis, seed):
    designs = _population(700, seed, chis)
    designs.insert(5, Design(5.0, 0.5, 1.9, 1.9))  # the paper's unstable example
    ref = [check_stability(d, plant, model) for d in designs]
    for chunk in (len(designs), 37):
        got = []
        for i in range(0, len(designs), chunk):
            got += check_stability_batch(designs[i : i + chunk], plant, model)
        assert len(got) == len(ref)
        bad = [i for i, (a, b) in enumerate(zip(got, ref, strict=True)) if not _identical(a, b)]
        assert not bad, (bad[:5], [designs[i] for i in bad[:5]])
    n_stable = sum(r.stable for r in ref)
    if plant.K > 0:
        assert 0 < n_stable < len(ref)  # both verdicts occur
    else:
        # positive gains on a negative plant gain: positive feedback, an odd count
        assert n_stable == 0 and all(r.rhp_zeros % 2 == 1 for r in ref if r.converged)
    if model is None and plant == PAPER:
        assert ref[5].rhp_zeros == 2 and not got[5].stable


def test_batch_options_and_bad_input():
    d = [Design(0.7, 0.7 / 54, 1.0, 1.0), Design(5.0, 0.5, 1.9, 1.9)]
    opts = dict(refine_margins=False, points_per_decade=7.0, max_refine=3)
    for a, b in zip(check_stability_batch(d, PAPER, **opts),
                    [check_stability(x, PAPER, **opts) for x in d], strict=True):
        assert _identical(a, b)
    assert check_stability_batch([], PAPER) == []
    with pytest.raises(ValueError, match=r"designs\[1\].*chi"):
        check_stability_batch([d[0], Design(1.0, 0.1, 1.0, 3.5)], Plant(1.0, 20.0, 3.0))
    with pytest.raises(ValueError, match=r"designs\[0\]"):
        check_stability_batch([(1.0, 0.1, 1.0, 1.0)], PAPER)
    with pytest.raises(ValueError, match="plant"):
        check_stability_batch(d, None)
    with pytest.raises(ValueError, match="max_refine"):
        check_stability_batch(d, PAPER, max_refine=0)
