"""Inverse Laplace engines against closed-form transform pairs."""

import numpy as np
import pytest
from scipy.special import gammainc, hyp1f1

from fosp_utils.invlap import FourierSeries, Talbot, fourier_invert, talbot_invert

DT, L = 1 / 16, 2**15
T_GRID = np.arange(16001) * DT


def lag_step(chi, T=20.0):
    """Step response of (Ts+1)^-chi: the regularised lower incomplete gamma."""
    return (lambda s: np.exp(-chi * np.log1p(T * s)) / s), (lambda t: gammainc(chi, t / T))


def fopi_step(lam, a=0.05):
    """Step response of (1 + a/s)^lam: 1F1(-lam; 1; -a t)."""
    return (lambda s: np.exp(lam * np.log1p(a / s)) / s), (lambda t: hyp1f1(-lam, 1, -a * t))


def resonant_step(sigma=0.01, w=1.0):
    """Step response of 1/((s+sigma)^2 + w^2), a lightly damped pole pair."""
    def f(t):
        return (1 - np.exp(-sigma * t) * (np.cos(w * t) + sigma / w * np.sin(w * t))) / (
            sigma**2 + w**2
        )
    return (lambda s: 1 / (s * ((s + sigma) ** 2 + w**2))), f


@pytest.mark.parametrize("chi", [0.2, 0.7, 1.0, 1.5, 3.3])
def test_talbot_gamma_lag(chi):
    F, f = lag_step(chi)
    t = np.array([1e-12, 1e-6, 1e-3, 0.1, 1.0, 2.0, 10.0, 100.0])
    assert np.max(np.abs(talbot_invert(F, t) - f(t))) < 1e-11


@pytest.mark.parametrize("lam", [0.3, 1.0, 1.7])
def test_talbot_fractional_pi(lam):
    F, f = fopi_step(lam)
    t = np.array([1e-9, 1e-3, 0.5, 2.0, 20.0])
    assert np.max(np.abs(talbot_invert(F, t) - f(t))) < 1e-10


def test_talbot_misses_lightly_damped_poles_at_long_times():
    # The known failure that makes the simulator switch to the Fourier series:
    # poles at +-1i are outside the contour once 0.8 N / t < 1.
    F, f = resonant_step()
    assert abs(talbot_invert(F, [1.0])[0] - f(1.0)) < 1e-10
    assert abs(talbot_invert(F, [200.0])[0] - f(200.0)) > 1e-3


@pytest.mark.parametrize("chi", [0.2, 0.4, 1.0, 1.8, 3.5])
def test_fourier_gamma_lag_beyond_two_seconds(chi):
    F, f = lag_step(chi)
    got = fourier_invert(F, DT, L, n_out=16001)
    err = np.abs(got - f(T_GRID))[32:]
    assert np.max(err) < 1e-9


def test_fourier_lightly_damped_poles():
    F, f = resonant_step()
    got = fourier_invert(F, DT, L, n_out=16001)
    assert np.max(np.abs(got - f(T_GRID))[32:]) < 1e-8


@pytest.mark.parametrize("lam", [0.3, 1.3])
def test_fourier_fractional_pi(lam):
    # (1 + a/s)^lam grows like t^lam; aliasing of the growth sets the tolerance.
    F, f = fopi_step(lam)
    got = fourier_invert(F, DT, L, n_out=16001)
    assert np.max(np.abs(got - f(T_GRID))[32:]) < 1e-8


def test_tail_correction_is_what_makes_short_times_accurate():
    F, f = lag_step(0.2)
    raw = fourier_invert(F, DT, L, n_out=64, tail_terms=0)
    corrected = fourier_invert(F, DT, L, n_out=64)
    ref = f(T_GRID[:64])
    assert np.abs(raw - ref)[32] > 1e-4
    assert np.abs(corrected - ref)[32] < 1e-9


def test_batch_dimension_matches_single_calls():
    m = FourierSeries(DT, 1024)
    s = m.nodes()
    F1, _ = lag_step(0.5)
    F2, _ = resonant_step()
    both = m.combine(np.stack([F1(s), F2(s)]), 300)
    assert np.array_equal(both[0], m.combine(F1(s), 300))
    assert np.array_equal(both[1], m.combine(F2(s), 300))


@pytest.mark.parametrize(
    "kwargs, name",
    [({"dt": 0.0, "L": 64}, "dt"), ({"dt": 0.1, "L": 63}, "L"),
     ({"dt": 0.1, "L": 64, "aliasing": 2.0}, "aliasing"),
     ({"dt": 0.1, "L": 64, "tail_terms": -1}, "tail_terms")],
)
def test_fourier_rejects_bad_settings(kwargs, name):
    with pytest.raises(ValueError, match=name):
        FourierSeries(**kwargs)


def test_talbot_rejects_bad_input():
    with pytest.raises(ValueError, match="N"):
        Talbot(7)
    with pytest.raises(ValueError, match="t must be"):
        Talbot().nodes([0.0, 1.0])


def test_strided_differences_beat_rounding_of_unit_differences():
    # High-order unit-step differences of a slowly varying tail are rounding
    # noise; differencing an interpolant through samples 32 apart is not.
    F, f = lag_step(0.2)
    ref = f(T_GRID[:40])
    unit = fourier_invert(F, DT, L, n_out=40, tail_terms=8, tail_stride=1)
    strided = fourier_invert(F, DT, L, n_out=40, tail_terms=8, tail_stride=32)
    assert np.abs(unit - ref)[32] > 1e-6
    assert np.abs(strided - ref)[32] < 1e-11


def test_overwrite_gives_the_same_bits_and_uses_the_input_as_scratch():
    m = FourierSeries(0.05, 4096)
    s = m.nodes()
    F = np.stack([1.0 / (s * (10 * s + 1) ** c) for c in (0.5, 1.5, 3.0)])
    ref = m.combine(F.copy(), 1500)
    G = F.copy()
    out = m.combine(G, 1500, overwrite=True)
    assert np.array_equal(out, ref)
    assert not np.array_equal(G, F)  # the Nyquist column was cleared in place
    # a non-complex128 input is never overwritten
    F32 = F.astype(np.complex64)
    before = F32.copy()
    m.combine(F32, 1500, overwrite=True)
    assert np.array_equal(F32, before)
