"""Tests of fosp_utils.approx_sim: the rational loop against exact references.

Oracles: mpmath Talbot inversion (25 digits) of the exact irrational loop,
written out here from the block equations of Fig. 1; the rational loop of the
integer design (lam = chi = 1), which needs no approximation, as polynomials
in scipy.signal; the terminal value theorem (y -> r, u -> r/K - d); and, when
present, the exact simulator fosp_utils.simulate.
"""

from __future__ import annotations

import mpmath as mp
import numpy as np
import pytest
import scipy.signal

from fosp_utils.approx import ApproxSettings
from fosp_utils.approx_sim import (
    DIRECT_PORT_SETTINGS,
    closed_loop,
    direct_port_simulate,
    simulate_approx,
)
from fosp_utils.models import Plant
from fosp_utils.scenario import Scenario
from fosp_utils.simulate import evaluate

PLANT = Plant()  # 1/(20 s + 1)**4, the paper's example
SHORT = Scenario(t_r=1.0, r=1.0, t_d=60.0, d=5.0, t_end=120.0, dt=1.0 / 16.0)


def _mp_step(kp, ki, lam, chi, name, tau, K=1.0, T=20.0, n=4.0):
    """Step response of Y/R or Y/D of the exact loop at tau > 0 s (perfect model)."""
    kp, ki, lam, chi = (mp.mpf(v) for v in (kp, ki, lam, chi))

    def maps(s):
        gc = mp.power(kp + ki / s, lam)
        g = K * mp.power(1 + T * s, -n)
        gp1 = K * mp.power(1 + T * s, -chi)
        g3 = gp1 * (1 - mp.power(1 + T * s, -(n - chi)))
        den = 1 + gc * (g + g3)
        return {"yr": g * gc / den, "yd": g * (1 + gc * g3) / den}[name]

    with mp.workdps(25):
        return float(mp.invertlaplace(lambda s: maps(s) / s, tau, method="talbot"))


@pytest.mark.parametrize(("kp", "ki", "lam", "chi"), [(1.5, 0.08, 1.2, 0.8), (2.0, 0.1, 0.6, 0.4)])
def test_output_matches_mpmath_inversion(kp, ki, lam, chi):
    res = simulate_approx(kp, ki, lam, chi, PLANT)
    for t in (40.0, 150.0, 480.0, 560.0, 900.0):
        k = round(t / res.t[1])
        exact = _mp_step(kp, ki, lam, chi, "yr", t - 5.0)
        if t > 500.0:
            exact += 5.0 * _mp_step(kp, ki, lam, chi, "yd", t - 500.0)
        assert res.y[k] == pytest.approx(exact, abs=2e-4)


def test_integer_design_matches_rational_loop():
    # lam = chi = 1: Gc = (kp s + ki)/s and Gp1 = 1/(T s + 1) are rational, so
    # with a perfect model Y/R = G Gc / (1 + Gc Gp1) exactly.
    kp, ki, T = 0.8, 0.03, 20.0
    num = np.polymul([kp, ki], [1.0])
    lag4 = np.poly1d([T, 1.0]) ** 4
    den_yr = np.polyadd(np.polymul([1.0, 0.0], [T, 1.0]), [kp, ki])  # s (Ts+1) + kp s + ki
    yr = scipy.signal.lti(np.polymul(num, [T, 1.0]), np.polymul(lag4.coeffs, den_yr))
    res = simulate_approx(kp, ki, 1.0, 1.0, PLANT, scenario=SHORT)
    tracking = (res.t >= SHORT.t_r) & (res.t < SHORT.t_d)
    _, y_exact = scipy.signal.step(yr, T=res.t[tracking] - SHORT.t_r)
    assert np.allclose(res.y[tracking], y_exact, atol=1e-9)
    assert res.blocks.Gc.nstates == 1 and res.blocks.Gp1.nstates == 1


@pytest.mark.parametrize(
    ("kp", "ki", "lam", "chi", "K"),
    [(0.5, 0.02, 0.3, 1.8, 1.0), (2.0, 0.1, 0.6, 0.4, 2.0), (1.0, 0.05, 1.5, 1.2, 0.5),
     (5.0, 0.3, 1.8, 0.2, 1.0)],
)
def test_terminal_values(kp, ki, lam, chi, K):
    plant = Plant(K=K)
    res = simulate_approx(kp, ki, lam, chi, plant)
    # Terminal value theorem on the rational loop: Y/R(0) = 1, Y/D(0) = 0,
    # U/R(0) = 1/K, U/D(0) = -1.
    dc = np.real(np.asarray(res.system.dcgain()))
    assert np.allclose(dc, [[1.0, 0.0], [1.0 / K, -1.0]], atol=1e-9)
    # And in time. The exact error decays only like t**-lam, and so does the
    # rational one until t ~ 1/wb; beyond, the exact integrator makes the
    # decay exponential, but with the small residual integral gain left by the
    # approximated fractional part (slowest pole ~5e-8 rad/s for lam = 0.3).
    # ZOH is exact for any dt, so a coarse grid reaches that far.
    long = Scenario(t_r=0.0, t_d=0.0, t_end=1e10, dt=1e6)
    res = simulate_approx(kp, ki, lam, chi, plant, scenario=long)
    assert res.y[-1] == pytest.approx(1.0, abs=1e-6)
    assert res.u[-1] == pytest.approx(1.0 / K - 5.0, abs=1e-6)


def test_energy_is_exact_integral_of_u_squared():
    # A fine-grid trapezoid converges to the same integral; the exact form must
    # not depend on the grid at all. kp**lam = 20**1.8 makes a sharp layer.
    design = (20.0, 2.0, 1.8, 0.2)
    coarse = simulate_approx(*design, PLANT, scenario=_window(1.0 / 16.0))
    traps = []
    for dt in (2.0**-13, 2.0**-14):
        fine = simulate_approx(*design, PLANT, scenario=_window(dt))
        assert coarse.energy == pytest.approx(fine.energy, rel=1e-9)
        traps.append(float(np.trapezoid(fine.u**2, fine.t)))
    # The trapezoid converges only like dt**1 across the layer, where u falls
    # from kp**lam like t**-chi, so extrapolate it to first order before comparing.
    assert coarse.energy == pytest.approx(2.0 * traps[1] - traps[0], rel=2e-4)


def _window(dt: float) -> Scenario:
    return Scenario(t_r=1.0, t_d=2.0, t_end=4.0, dt=dt)


@pytest.mark.parametrize(
    ("kp", "ki", "lam", "chi"),
    [(1.5, 0.08, 1.2, 0.8), (0.8, 0.04, 0.3, 1.8), (5.0, 0.3, 1.8, 0.2), (3.0, 0.2, 0.9, 0.6)],
)
def test_objectives_match_exact_simulator(kp, ki, lam, chi):
    ev = evaluate(kp, ki, lam, chi, PLANT)
    res = simulate_approx(kp, ki, lam, chi, PLANT)
    # Accuracy target of the defaults: ITAE within 1 %, energy within 2 %.
    assert res.itae == pytest.approx(ev.itae, rel=0.01)
    assert res.energy == pytest.approx(ev.energy, rel=0.02)


def test_predictor_variants_agree():
    a = simulate_approx(1.5, 0.08, 1.2, 0.8, PLANT, scenario=SHORT)
    b = simulate_approx(1.5, 0.08, 1.2, 0.8, PLANT, scenario=SHORT, predictor="product")
    assert np.max(np.abs(a.y - b.y)) < 1e-3


def test_direct_port_agrees_with_zoh_on_same_blocks():
    sc = Scenario(t_r=1.0, t_d=10.0, t_end=20.0, dt=1.0 / 16.0)
    port = direct_port_simulate(1.5, 0.08, 1.2, 0.8, PLANT, scenario=sc)
    zoh = simulate_approx(1.5, 0.08, 1.2, 0.8, PLANT, scenario=sc, settings=DIRECT_PORT_SETTINGS)
    step = round(sc.dt / (port.t[1] - port.t[0]))
    # forced_response ramps each input step over one 0.5 ms sample; nothing else differs.
    assert np.max(np.abs(port.y[::step] - zoh.y)) < 1e-4


def test_closed_loop_is_well_posed_with_feedthrough():
    # chi < 1 and lam != 1 give Gc, Gp1 and G3 direct feedthrough terms.
    res = simulate_approx(2.0, 0.1, 0.6, 0.4, PLANT, scenario=SHORT)
    sys = closed_loop(res.blocks)
    # At s = inf, U/R = Gc / (1 + Gc (G3 + G)) with G(inf) = 0 for n = 4.
    gc_inf = float(res.blocks.Gc.D[0, 0])
    g3_inf = float(res.blocks.G3.D[0, 0])
    assert float(sys.D[1, 0]) == pytest.approx(gc_inf / (1.0 + gc_inf * g3_inf))


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"lam": 2.5}, "lam"),
        ({"chi": 4.5}, "chi"),
        ({"kp": 0.0}, "kp"),
        ({"predictor": "smith"}, "predictor"),
    ],
)
def test_bad_input_names_parameter(kwargs, name):
    args = {"kp": 1.0, "ki": 0.05, "lam": 1.2, "chi": 0.8} | kwargs
    with pytest.raises(ValueError, match=name):
        simulate_approx(plant=PLANT, scenario=SHORT, **args)


def test_unstable_design_raises():
    # kp=5, ki=0.5, lam=chi=1.9: Delta has two RHP zeros (tests/stability_test.py).
    with pytest.raises(ValueError, match="unstable"):
        simulate_approx(5.0, 0.5, 1.9, 1.9, PLANT, scenario=SHORT, settings=ApproxSettings())
