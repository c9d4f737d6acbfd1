"""Tests of fosp_utils.baselines against hand computations and closed forms."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from fosp_utils import Plant, evaluate
from fosp_utils.baselines import (
    FOPDT,
    amigo_pi,
    fixed_order_objective,
    half_rule,
    simc_pi,
    simulate_smith,
    smith_objective,
    smith_stability,
)
from fosp_utils.scenario import Scenario


def test_half_rule_equal_lags():
    # n = 4 lags of 20 s: keep 20 + 10, the rest (10 + 20 + 20) is dead time.
    assert half_rule(Plant(K=2.0, T=20.0, n=4.0)) == FOPDT(2.0, 30.0, 50.0)
    assert half_rule(Plant(T=10.0, n=3.0)) == FOPDT(1.0, 15.0, 15.0)
    with pytest.raises(ValueError, match="n > 1.5"):
        half_rule(Plant(n=1.2))


def test_simc_hand_values():
    # Skogestad (2003) Eq. (27)-(28) with tau_c = theta, worked by hand:
    # Kc = 30 / (1 * (50 + 50)) = 0.3, tau_I = min(30, 400) = 30.
    g = simc_pi(FOPDT(1.0, 30.0, 50.0))
    assert g.kp == pytest.approx(0.3, rel=1e-15)
    assert g.tau_i == pytest.approx(30.0, rel=1e-15)
    # Lag-dominant case, where tau_I is cut to 4 (tau_c + theta):
    # k = 2, tau = 100, theta = 5, tau_c = 5: Kc = 100 / (2 * 10) = 5, tau_I = 40.
    g = simc_pi(FOPDT(2.0, 100.0, 5.0))
    assert (g.kp, g.tau_i) == pytest.approx((5.0, 40.0), rel=1e-15)
    g = simc_pi(FOPDT(2.0, 100.0, 5.0), tau_c=15.0)
    assert (g.kp, g.tau_i) == pytest.approx((2.5, 80.0), rel=1e-15)


def test_amigo_hand_values():
    # Astrom & Hagglund (2004): L = 50, T = 30.
    # K Kc = 0.15 + (0.35 - 1500/6400) * 30/50 = 0.15 + 0.115625 * 0.6 = 0.219375
    # Ti = 0.35*50 + 13*50*900 / (900 + 18000 + 17500) = 17.5 + 585000/36400
    g = amigo_pi(FOPDT(1.0, 30.0, 50.0))
    assert g.kp == pytest.approx(0.219375, rel=1e-14)
    assert g.tau_i == pytest.approx(17.5 + 585000.0 / 36400.0, rel=1e-14)
    # Gain scales as 1/K.
    assert amigo_pi(FOPDT(4.0, 30.0, 50.0)).kp == pytest.approx(0.219375 / 4, rel=1e-14)
    with pytest.raises(ValueError, match="dead time"):
        amigo_pi(FOPDT(1.0, 30.0, 0.0))


@pytest.mark.parametrize("kp, ki", [(0.3, 0.01), (0.6, 0.012), (0.2, 0.004)])
def test_plain_pi_matches_exact_simulator(kp, ki):
    # Without a predictor the loop is the package's lam = 1, chi = n loop,
    # computed there by Laplace inversion (no time stepping at all).
    res = simulate_smith(kp, ki, Plant(), None)
    ev = evaluate(kp, ki, 1.0, 4.0)
    assert res.itae[0] == pytest.approx(ev.itae, rel=1e-9)
    assert res.energy[0] == pytest.approx(ev.energy, rel=1e-9)


def _closed_form_perfect_fopdt(kp, ki, K, tau, theta, sc: Scenario, t):
    """y(t) of PI + Smith predictor on the plant K e^{-theta s}/(tau s+1), perfect model.

    Y = e^{-theta s} T0 R + (G0 e^{-theta s} - G0 T0 e^{-2 theta s}) D with the
    delay-free loop T0 = C G0 / (1 + C G0), C = kp + ki/s, G0 = K/(tau s + 1).
    """
    num_c, den_c = [kp, ki], [1.0, 0.0]
    num_g, den_g = [K], [tau, 1.0]
    L_num, L_den = np.polymul(num_c, num_g), np.polymul(den_c, den_g)
    T0 = signal.lti(L_num, np.polyadd(L_den, L_num))
    G0T0 = signal.lti(np.polymul(num_g, L_num), np.polymul(den_g, np.polyadd(L_den, L_num)))
    G0 = signal.lti(num_g, den_g)

    def step(sys, shift):
        tt = t - shift
        out = np.zeros_like(t)
        on = tt > 0
        out[on] = signal.step(sys, T=np.r_[0.0, tt[on]])[1][1:]
        return out

    return (sc.r * step(T0, sc.t_r + theta)
            + sc.d * (step(G0, sc.t_d + theta) - step(G0T0, sc.t_d + 2 * theta)))


@pytest.mark.parametrize("kp, ki, theta", [(1.0, 0.03, 50.0), (2.5, 0.1, 20.0), (0.5, 0.02, 7.5)])
def test_smith_perfect_model_is_shifted_delay_free_loop(kp, ki, theta):
    K, tau = 1.5, 30.0
    sc = Scenario(t_r=5.0, t_d=300.0, t_end=600.0, dt=0.125)
    res = simulate_smith(kp, ki, Plant(K=K, T=tau, n=1.0), FOPDT(K, tau, theta), sc,
                         plant_delay=theta)
    y_ref = _closed_form_perfect_fopdt(kp, ki, K, tau, theta, sc, res.t)
    assert np.max(np.abs(res.y[0] - y_ref)) < 1e-9


def test_batch_equals_single_runs():
    m = half_rule(Plant())
    batch = simulate_smith([0.4, 0.8], [0.01, 0.02], Plant(), m)
    one = simulate_smith(0.8, 0.02, Plant(), m)
    np.testing.assert_allclose(batch.y[1], one.y[0], rtol=0, atol=1e-12)
    assert batch.itae[1] == pytest.approx(one.itae[0], rel=1e-12)


def test_smith_terminal_values():
    # Integral action: y -> r and u -> r/K - d after the load.
    res = simulate_smith(0.8, 0.02, Plant(), half_rule(Plant()),
                         Scenario(t_end=3000.0))
    assert res.y[0, -1] == pytest.approx(1.0, abs=1e-6)
    assert res.u[0, -1] == pytest.approx(-4.0, abs=1e-5)


def _routh_stable(kp, ki, plant):
    # Characteristic polynomial s (T s + 1)^n + K (kp s + ki) for integer n.
    p = np.polymul([1.0, 0.0], np.poly1d([plant.T, 1.0]) ** round(plant.n))
    p = np.polyadd(p, plant.K * np.array([kp, ki]))
    return bool(np.all(np.roots(p).real < 0))


@pytest.mark.parametrize("kp, ki", [(0.3, 0.01), (1.0, 0.05), (3.0, 0.2), (0.9, 0.1), (2.0, 0.01)])
def test_stability_without_predictor_matches_roots(kp, ki):
    assert smith_stability(kp, ki, Plant(), None)[0] == _routh_stable(kp, ki, Plant())


def test_stability_with_predictor():
    m = half_rule(Plant())
    # A moderate design is stable, and its time response stays bounded.
    assert smith_stability(0.8, 0.02, Plant(), m) == (True, 0)
    # High gain with the predictor: unstable (the model mismatch G - Gm0 e^{-theta s}
    # is in the loop), by a slowly growing oscillation that the simulation must show.
    stable, z = smith_stability(5.0, 0.5, Plant(), m)
    assert not stable and z % 2 == 0 and z > 0
    res = simulate_smith(5.0, 0.5, Plant(), m, Scenario(t_d=1500.0, t_end=3000.0))
    early = np.max(np.abs(res.y[0, res.t < 500]))
    late = np.max(np.abs(res.y[0, res.t > 2500]))
    assert late > 20 * early


def test_objectives_mark_unstable_designs():
    X = np.array([[0.3, 0.01], [3.0, 0.2]])
    F = fixed_order_objective(1.0, 4.0)(X)
    assert np.all(np.isfinite(F[0])) and np.all(np.isinf(F[1]))
    Fs = smith_objective(Plant(), None)(X)
    np.testing.assert_allclose(Fs[0], F[0], rtol=1e-9)
    assert np.all(np.isinf(Fs[1]))


def test_bad_arguments():
    with pytest.raises(ValueError, match="integer multiple"):
        simulate_smith(1.0, 0.1, Plant(), FOPDT(1.0, 30.0, 50.01))
    with pytest.raises(ValueError, match="integer plant order"):
        simulate_smith(1.0, 0.1, Plant(n=3.5), None)
    with pytest.raises(ValueError, match="positive"):
        simulate_smith(-1.0, 0.1)
    with pytest.raises(ValueError, match="theta"):
        FOPDT(1.0, 30.0, -1.0)


@pytest.mark.parametrize("K", [1.0, 2.5, -1.0, -0.3])
@pytest.mark.parametrize("kp, ki", [(0.3, 0.01), (2.0, 0.2), (0.05, 0.002)])
def test_smith_stability_without_predictor_matches_polynomial_roots(K, kp, ki):
    # No predictor, integer plant: Delta = 0 is the polynomial
    # s (T s + 1)^4 + K (kp s + ki) = 0, whose roots numpy finds directly.
    char = np.polyadd(np.polymul([1.0, 0.0], np.poly1d([20.0, 1.0]) ** 4), K * np.array([kp, ki]))
    rhp = int(np.sum(np.roots(char).real > 0))
    assert smith_stability(kp, ki, Plant(K=K)) == (rhp == 0, rhp)
