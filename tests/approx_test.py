"""Tests of fosp_utils.approx against closed forms and definitions.

Oracles: the exact responses (kp + ki/s)**lam and (T s + 1)**-chi evaluated
directly; the gamma-kernel step response gammainc(chi, t/T) of (T s+1)**-chi;
the step response 1F1(-lam; 1; -a t) of (1 + a/s)**lam (mpmath); the defining
magnitude and phase of s**alpha.
"""

from __future__ import annotations

import control
import mpmath
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.special import gammainc

from fosp_utils.approx import (
    METHODS,
    ApproxSettings,
    approx_core,
    approx_fopi,
    approx_fractional_power,
    approx_lag,
    zpk_ss,
)

ALL_METHODS = sorted(METHODS)
# Log-response tolerances inside the band. The fit targets ~1e-4 (two pairs a
# decade); Oustaloup-type filters with N = 5 over 8 decades ripple by a few
# percent, worst near the band edges, so they are checked a decade inside.
LOG_TOL = {"fit": 2e-3, "oustaloup": 0.1, "refined_oustaloup": 0.25}
INSET = {"fit": 1.0, "oustaloup": 10.0, "refined_oustaloup": 10.0}


def freq(sys: control.StateSpace, w: np.ndarray) -> np.ndarray:
    return np.array([complex(sys(1j * wi)) for wi in w])


def band(s: ApproxSettings, method: str, n: int = 60) -> np.ndarray:
    k = INSET[method]
    return np.logspace(np.log10(s.wb * k), np.log10(s.wh / k), n)


def assert_in_band(sys: control.StateSpace, exact, s: ApproxSettings) -> None:
    """Log-response error of ``sys`` against ``exact(w)`` inside the band, within tolerance."""
    w = band(s, s.method)
    err = np.log(freq(sys, w) / exact(w))
    assert np.max(np.abs(err)) < LOG_TOL[s.method]


def step(sys: control.StateSpace, t: np.ndarray) -> np.ndarray:
    return control.step_response(sys, T=t).outputs


@pytest.mark.parametrize("method", ALL_METHODS)
@pytest.mark.parametrize("lam", [0.2, 0.7, 1.0, 1.3, 1.9])
def test_fopi_frequency_response_in_band(method, lam):
    s = ApproxSettings(method=method)
    kp, ki = 2.0, 0.1
    assert_in_band(approx_fopi(kp, ki, lam, s), lambda w: (kp + ki / (1j * w)) ** lam, s)


@pytest.mark.parametrize("method", ALL_METHODS)
@pytest.mark.parametrize("order", [0.2, 0.5, 0.95, 1.4, 3.7])
def test_lag_frequency_response_in_band(method, order):
    s = ApproxSettings(method=method)
    T, K = 20.0, 1.5
    assert_in_band(approx_lag(T, order, K, s), lambda w: K / (1.0 + 1j * w * T) ** order, s)


@given(
    order=st.floats(0.01, 4.99),
    T=st.floats(0.1, 100.0),
    gain=st.floats(-10.0, 10.0).filter(lambda g: abs(g) > 1e-3),
    method=st.sampled_from(ALL_METHODS),
)
@settings(max_examples=40, deadline=None)
def test_lag_dc_gain_exact_and_stable(order, T, gain, method):
    sys = approx_lag(T, order, gain, ApproxSettings(method=method))
    # Exact up to the rounding of evaluating -C A^-1 B + D itself.
    assert float(np.real(sys.dcgain())) == pytest.approx(gain, rel=1e-10)
    assert np.all(np.linalg.eigvals(sys.A).real < 0.0)


@given(
    kp=st.floats(0.05, 50.0),
    ki=st.floats(1e-3, 10.0),
    lam=st.floats(0.01, 1.99),
    method=st.sampled_from(ALL_METHODS),
)
@settings(max_examples=40, deadline=None)
def test_fopi_one_exact_integrator_rest_stable(kp, ki, lam, method):
    sys = approx_fopi(kp, ki, lam, ApproxSettings(method=method))
    eig = np.sort(np.linalg.eigvals(sys.A).real)[::-1]
    assert eig[0] == 0.0  # the integrator is a structural zero of A
    assert np.all(eig[1:] < 0.0)
    # High-frequency gain kp**lam is kept exactly (factor form is 1 at s = inf).
    assert float(sys.D[0, 0]) == pytest.approx(kp**lam, rel=1e-12)


@pytest.mark.parametrize("method", ALL_METHODS)
def test_integer_orders_are_exact(method):
    s = ApproxSettings(method=method)
    w = np.logspace(-4, 3, 30)
    lag = approx_lag(20.0, 3.0, 2.0, s)
    assert lag.nstates == 3
    assert np.allclose(freq(lag, w), 2.0 / (20j * w + 1.0) ** 3, rtol=1e-12, atol=0)
    pi = approx_fopi(0.7, 0.013, 1.0, s)
    assert pi.nstates == 1
    assert np.allclose(freq(pi, w), 0.7 + 0.013 / (1j * w), rtol=1e-12, atol=0)


@pytest.mark.parametrize("chi", [0.2, 0.5, 0.8, 1.5])
def test_lag_step_matches_gamma_kernel(chi):
    T = 20.0
    t = np.linspace(0.0, 400.0, 4001)
    y = step(approx_lag(T, chi, 1.0, ApproxSettings()), t)
    exact = gammainc(chi, t / T)
    # Away from t = 0 (the band ends at 1e3 rad/s) the fit is good to ~1e-4.
    mask = t >= 1.0
    assert np.max(np.abs(y[mask] - exact[mask])) < 1e-3


@pytest.mark.parametrize("lam", [0.3, 0.8, 1.5])
def test_fopi_step_matches_hypergeometric(lam):
    a = 0.05
    t = np.linspace(0.0, 1000.0, 2001)
    y = step(approx_fopi(1.0, a, lam, ApproxSettings()), t)
    for tk in (1.0, 10.0, 100.0, 1000.0):
        k = int(np.searchsorted(t, tk))
        exact = float(mpmath.hyp1f1(-lam, 1, -a * tk))
        assert y[k] == pytest.approx(exact, rel=2e-3)


def test_fopi_step_scales_with_kp():
    # (kp + ki/s)**lam = kp**lam (1 + (ki/kp)/s)**lam: step is kp**lam 1F1(-lam; 1; -a t).
    kp, ki, lam = 3.0, 0.3, 0.6
    t = np.linspace(0.0, 50.0, 501)
    y = step(approx_fopi(kp, ki, lam, ApproxSettings()), t)
    exact = kp**lam * float(mpmath.hyp1f1(-lam, 1, -(ki / kp) * 50.0))
    assert y[-1] == pytest.approx(exact, rel=2e-3)


@pytest.mark.parametrize("method", ["oustaloup", "refined_oustaloup"])
@pytest.mark.parametrize("alpha", [-0.6, 0.5])
def test_bare_operator_matches_definition(method, alpha):
    s = ApproxSettings(method=method, wb=1e-3, wh=1e3, order=5)
    w = np.logspace(-1, 1, 9)
    h = freq(approx_fractional_power(alpha, s), w)
    # Oustaloup spends 2N+1 = 11 pairs on 6 decades, the refined filter N = 5
    # pairs plus its quadratic, so its ripple is a few degrees.
    deg = {"oustaloup": 1.0, "refined_oustaloup": 5.0}[method]
    assert np.allclose(np.abs(h), w**alpha, rtol=0.1)
    assert np.allclose(np.angle(h, deg=True), 90.0 * alpha, atol=deg)


def test_zpk_ss_matches_factored_form():
    z = np.array([-0.3, -2.0])
    p = np.array([-1e-4, -0.5, -40.0])
    sys = zpk_ss(z, p, 7.0)
    s = np.array([0.01j, 1j, 3.0 + 4j])
    expected = 7.0 * np.prod(s[:, None] - z, axis=1) / np.prod(s[:, None] - p, axis=1)
    assert np.allclose([complex(sys(v)) for v in s], expected, rtol=1e-12)


def test_core_factor_is_one_at_origin_and_stable():
    for method in ALL_METHODS:
        core = approx_core(-0.4, 1e-3, 1e4, ApproxSettings(method=method))
        assert core.response(np.array([0.0]))[0] == 1.0
        assert min(core.zeros + core.poles) > 0.0


@pytest.mark.parametrize(
    ("call", "name"),
    [
        (lambda: ApproxSettings(method="vector"), "method"),
        (lambda: ApproxSettings(wb=0.0), "wb"),
        (lambda: ApproxSettings(wb=10.0, wh=1.0), "wh"),
        (lambda: ApproxSettings(order=0), "order"),
        (lambda: ApproxSettings(order=2.5), "order"),
        (lambda: approx_lag(0.0, 1.5, 1.0, ApproxSettings()), "T"),
        (lambda: approx_lag(20.0, -1.0, 1.0, ApproxSettings()), "order"),
        (lambda: approx_lag(20.0, 1.0, float("nan"), ApproxSettings()), "gain"),
        (lambda: approx_fopi(-1.0, 0.1, 0.5, ApproxSettings()), "kp"),
        (lambda: approx_fopi(1.0, 0.0, 0.5, ApproxSettings()), "ki"),
        (lambda: approx_fopi(1.0, 0.1, 2.0, ApproxSettings()), "lam"),
        (lambda: approx_core(1.0, 1e-3, 1e3, ApproxSettings()), "gamma"),
        (lambda: approx_core(0.5, 1e3, 1e-3, ApproxSettings()), "nu_hi"),
        (lambda: approx_fractional_power(0.5, ApproxSettings()), "settings.method"),
        (lambda: zpk_ss(np.array([-1.0, -2.0]), np.array([-1.0]), 1.0), "zeros"),
    ],
)
def test_bad_input_names_parameter(call, name):
    with pytest.raises(ValueError, match=name):
        call()


@pytest.mark.slow
def test_fit_is_bit_reproducible_whatever_the_allocation_history():
    # The fit's valley is flat; an optimiser whose rounding depends on memory
    # alignment (scipy's MINPACK here) ended at different fits in different
    # processes: this sequence gave two distinct results in 8 processes.
    import subprocess
    import sys

    code = (
        "import numpy as np\n"
        "junk = [np.empty(k) for k in range({n})]\n"
        "from fosp_utils.approx import _fit_cached\n"
        "fits = [_fit_cached(g, lo, 2e4, 2) for g in (-0.8, -0.2, 0.6) for lo in (0.2, 2e-4)]\n"
        "print(repr(fits))\n"
    )
    outs = {
        subprocess.run([sys.executable, "-c", code.format(n=n)], capture_output=True,
                       text=True, check=True).stdout
        for n in (0, 7, 23, 61, 3, 11, 0, 0)
    }
    assert len(outs) == 1
