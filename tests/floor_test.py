"""Tests of fosp_utils.floor: the high-gain limit against mpmath and the exact simulator."""

from __future__ import annotations

import mpmath as mp
import numpy as np
import pytest

from fosp_utils import Plant, Scenario, evaluate
from fosp_utils.floor import itae_floor, itae_limit, limit_output, limit_rhp_zeros


def _mp_limit_error(t, chi, n=4.0, T=20.0, K=1.0, t_r=5.0, r=1.0, t_d=500.0, d=5.0):
    """e = r - y of the limit, from the gamma-kernel steps written afresh in mpmath."""
    def step(order, t0):
        return mp.gammainc(order, 0, (t - t0) / T, regularized=True) if t > t0 else mp.mpf(0)
    y = r * step(n - chi, t_r) + d * K * (step(n, t_d) - step(2 * n - chi, t_d))
    return (r if t >= t_r else 0) - y


def _mp_itae(chi, lo, hi, pieces=40):
    """int_lo^hi |e| t dt by tanh-sinh on panels split at every sign change of e."""
    mp.mp.dps = 20
    f = lambda t: _mp_limit_error(t, chi)  # noqa: E731
    edges = [mp.mpf(lo) + (mp.mpf(hi) - lo) * (k / mp.mpf(pieces)) ** 2 for k in range(pieces + 1)]
    cuts = [edges[0]]
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        fa, fb = f(a + mp.mpf("1e-12")), f(b)
        if fa * fb < 0:
            cuts.append(mp.findroot(f, (a + mp.mpf("1e-12"), b), solver="anderson"))
        cuts.append(b)
    return float(sum(abs(mp.quad(lambda t: t * f(t), [a, b])) for a, b in zip(cuts[:-1], cuts[1:],
                                                                               strict=True)))


@pytest.mark.parametrize("chi", [0.6, 1.4])
def test_floor_against_mpmath_quadrature(chi):
    fl = itae_floor(chi)
    assert fl.tracking == pytest.approx(_mp_itae(chi, 5.0, 500.0), rel=1e-9)
    assert fl.load == pytest.approx(_mp_itae(chi, 500.0, 1000.0), rel=1e-9)
    assert fl.itae == fl.tracking + fl.load and fl.stable


def test_limit_output_against_inversion_of_the_limit_maps():
    # Y/R and Y/D at gain -> inf rebuilt from the block equations
    # (Gc (G + G3) dominating 1): G / (G + G3) and G G3 / (G + G3).
    mp.mp.dps = 25
    chi, n, T = 1.2, 4.0, 20.0
    G = lambda s: 1 / (T * s + 1) ** n  # noqa: E731
    Gp1 = lambda s: 1 / (T * s + 1) ** chi  # noqa: E731
    Gp2 = lambda s: 1 / (T * s + 1) ** (n - chi)  # noqa: E731
    G3 = lambda s: Gp1(s) * (1 - Gp2(s))  # noqa: E731
    yr = lambda s: G(s) / (G(s) + G3(s)) / s  # noqa: E731
    yd = lambda s: G(s) * G3(s) / (G(s) + G3(s)) / s  # noqa: E731
    for t in (30.0, 120.0, 480.0, 560.0, 900.0):
        want = mp.invertlaplace(yr, t - 5.0, method="talbot")
        if t > 500.0:
            want += 5 * mp.invertlaplace(yd, t - 500.0, method="talbot")
        assert limit_output(t, chi) == pytest.approx(float(want), rel=1e-10, abs=1e-12)


def test_tracking_part_is_the_gamma_moment_when_the_load_is_far():
    # Far from the load, int_t_r^inf t Q(a, (t-t_r)/T) dt = T (t_r a + T a (a+1)/2).
    sc = Scenario(t_r=5.0, t_d=4000.0, t_end=8000.0, d=0.0)
    for chi in (0.4, 1.0, 1.8):
        a, T = 4.0 - chi, 20.0
        want = T * (5 * a + T * a * (a + 1) / 2)
        assert itae_floor(chi, scenario=sc).tracking == pytest.approx(want, rel=1e-12)


@pytest.mark.parametrize("lam", [1.0, 0.5])
def test_exact_simulator_converges_to_the_floor_as_the_gain_grows(lam):
    chi = 1.0
    fl = itae_floor(chi).itae
    gaps = [evaluate(1.5 * c, 0.08 * c, lam, chi).itae / fl - 1 for c in (10.0, 100.0, 1000.0)]
    # The inner loop's error shrinks like 1 / c**lam: the gap falls by 10**lam a decade.
    assert all(g > 0 for g in gaps)
    for g0, g1 in zip(gaps[:-1], gaps[1:], strict=True):
        assert g1 / g0 == pytest.approx(10.0**-lam, rel=0.25)
    assert gaps[-1] < (3e-4 if lam == 1.0 else 0.06)


def test_a_finite_gain_design_goes_below_the_limit():
    # lam near 2 makes the inner loop overshoot; this design is from the GA's
    # archive: a near-floor, not a strict bound.
    ev = evaluate(1.53212228470529, 0.08376607303592964, 1.9514426994988439, 0.8)
    assert ev.stable and ev.itae < itae_floor(0.8).itae * (1 - 1e-3)


def test_numerical_limit_equals_the_closed_form_with_a_perfect_model():
    for chi in (0.2, 1.0, 1.8):
        a, b = itae_limit(chi), itae_floor(chi)
        assert a.itae == pytest.approx(b.itae, rel=1e-7)
        assert a.tracking == pytest.approx(b.tracking, rel=1e-6)


@pytest.mark.parametrize("n", [3.5, 4.5])
def test_mismatch_limit_against_the_simulator_at_high_gain(n):
    plant, model = Plant(n=n), Plant()
    lim = itae_limit(1.0, plant, model)
    assert lim.stable and limit_rhp_zeros(1.0, plant, model) == 0
    gaps = [evaluate(1.5 * c, 0.08 * c, 1.0, 1.0, plant=plant, model=model).itae / lim.itae - 1
            for c in (100.0, 1000.0)]
    assert 0 < gaps[1] < 3e-4 and gaps[1] / gaps[0] == pytest.approx(0.1, rel=0.25)
    # and the mismatch moves the limit away from the perfect-model floor
    assert abs(lim.itae / itae_floor(1.0).itae - 1) > 1e-3


def test_rhp_zero_count_sees_a_zero():
    # G + G3 = G - Gm + Gp1 equals K at s = 0 and behaves like Gp1 > 0 for
    # large real s. A plant of the wrong sign (K = -0.5) makes it change sign
    # on the positive real axis: one real zero in the RHP, found independently
    # of the phase count by bisection on the real axis.
    from scipy.optimize import brentq

    D = lambda x: -0.5 / (20 * x + 1) ** 4 - 1 / (20 * x + 1) ** 4 + 1 / (20 * x + 1)  # noqa: E731
    assert 0 < brentq(D, 1e-9, 10.0) < 10.0
    assert limit_rhp_zeros(1.0, Plant(K=0.5), Plant()) == 0
    assert limit_rhp_zeros(1.0, Plant(K=-0.5), Plant()) == 1
    assert not itae_limit(1.0, Plant(K=-0.5), Plant()).stable


def test_bad_input():
    with pytest.raises(ValueError, match="chi"):
        itae_floor(0.0)
    with pytest.raises(ValueError, match="chi"):
        itae_floor(4.5)
    with pytest.raises(ValueError, match="plant"):
        itae_floor(1.0, plant="4")
    with pytest.raises(ValueError, match="refine"):
        itae_limit(1.0, refine=0)
    assert np.all(limit_output([0.0, 5.0], 1.0) == 0.0)
