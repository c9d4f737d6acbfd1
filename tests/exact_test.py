"""The exact engine's objectives and self-check against python-control (integer case).

With lam = 1, chi = 1 and a perfect model of ``1/(20 s + 1)**4`` the loop is
rational: ``U/R = Q P / c`` and ``U/D = -K Q / (P**3 c)`` with ``P = 20 s + 1``,
``Q = kp s + ki`` and ``c = s P + K Q`` (plant ``K/P**4``). python-control simulates these step
responses on a fine grid, with no code from the package.
"""

import warnings

import control
import numpy as np
import pytest

from fosp_utils import AccuracyWarning, ExactSettings, Plant, Scenario, evaluate, simulate
from fosp_utils.exact import ACCURACY_THRESHOLD

KP, KI = 1.0, 0.02


def rational_u_maps(kp, ki, K=1.0):
    P, Q = np.array([20.0, 1.0]), np.array([kp, ki])
    c = np.polyadd(np.polymul([1.0, 0.0], P), K * Q)
    P3 = np.polymul(P, np.polymul(P, P))
    return control.tf(np.polymul(Q, P), c), control.tf(-K * Q, np.polymul(P3, c))


def _simpson(f, h):
    assert (f.size - 1) % 2 == 0
    return h / 3 * (f[0] + f[-1] + 4 * f[1:-1:2].sum() + 2 * f[2:-1:2].sum())


def oracle_energies(kp, ki, sc, K=1.0, settle=6000.0, h=1 / 64):
    """``integral u**2`` and ``integral (u - u_ss)**2`` over ``[0, t_end]``.

    ``u`` is smooth between the steps (lam = 1: no thin layer), so Simpson at
    ``h`` on python-control's exact-discretisation samples is accurate to far
    below 1e-9 relative; beyond ``settle`` seconds after the last step ``u`` is
    constant to rounding and its square is integrated exactly.
    """
    ur, ud = rational_u_maps(kp, ki, K)
    t_last = min(sc.t_end, sc.t_d + settle)
    t = np.arange(round((t_last - sc.t_r) / h) + 1) * h + sc.t_r

    def step(sys, t0):
        tau = t - t0
        out = np.zeros_like(t)
        on = tau >= 0
        out[on] = control.step_response(sys, T=tau[on]).outputs
        return out

    u = sc.r * step(ur, sc.t_r) + sc.d * step(ud, sc.t_d)
    uss = np.where(t >= sc.t_d, sc.r / K - sc.d, sc.r / K)
    k_d = round((sc.t_d - sc.t_r) / h)
    e = d = 0.0
    for sl in (slice(0, k_d + 1), slice(k_d, None)):
        # right-continuous u: the sample at t_d belongs to the later phase's limit
        uu, ss = u[sl].copy(), uss[sl].copy()
        if sl.start == 0:
            uu[-1] = sc.r * step(ur, sc.t_r)[k_d]  # the left limit at t_d
            ss[-1] = sc.r / K
        e += _simpson(uu * uu, h)
        d += _simpson((uu - ss) ** 2, h)
    u_end = sc.r / K - sc.d
    rest = sc.t_end - t_last
    if rest > 0:
        assert abs(u[-1] - u_end) < 1e-12
    return e + u_end**2 * rest, d


def test_energy_and_deviation_energy_against_python_control():
    sc = Scenario(t_end=1000.0)
    ev = evaluate(KP, KI, 1.0, 1.0)
    e, d = oracle_energies(KP, KI, sc)
    assert ev.energy == pytest.approx(e, rel=1e-8)
    assert ev.deviation_energy == pytest.approx(d, rel=1e-8)
    # not a restatement of the energy: the steady part is large here
    assert ev.deviation_energy < 0.5 * ev.energy


def test_deviation_energy_uses_the_real_plant_gain():
    # K = 2 with a perfect model: u settles at r/K and r/K - d
    plant = Plant(K=2.0)
    ev = evaluate(KP, KI, 1.0, 1.0, plant=plant)
    e, d = oracle_energies(KP, KI, Scenario(), K=2.0)
    assert ev.energy == pytest.approx(e, rel=1e-8)
    assert ev.deviation_energy == pytest.approx(d, rel=1e-8)


def test_unstable_design_has_infinite_deviation_energy():
    assert evaluate(5.0, 0.5, 1.9, 1.9).deviation_energy == np.inf


def test_long_horizon_is_accurate_or_warns():
    # Was 19 % high in energy with a quiet self-check: the engine now refines
    # its internal grid so that t_short spans enough steps.
    sc = Scenario(t_end=1e5, dt=1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error", AccuracyWarning)
        ev = evaluate(KP, KI, 1.0, 1.0, scenario=sc)
    e, d = oracle_energies(KP, KI, sc)
    assert ev.energy == pytest.approx(e, rel=1e-6)
    assert ev.deviation_energy == pytest.approx(d, rel=1e-6)
    assert ev.error.worst() < ACCURACY_THRESHOLD


def test_horizon_beyond_reach_is_refused():
    with pytest.raises(ValueError, match="exceeds what the exact method can hold"):
        evaluate(KP, KI, 1.0, 1.0, scenario=Scenario(t_end=1e6, dt=1.0))


def test_long_window_is_accurate():
    # t_short = 495 s used to move ITAE by 7e-5 (one wide Gauss panel across
    # the kink of |r - y|) while the self-check reported 5e-12.
    ev = evaluate(1.5, 0.08, 1.2, 0.8, settings=ExactSettings(t_short=495.0))
    ref = evaluate(1.5, 0.08, 1.2, 0.8)
    assert ev.itae == pytest.approx(ref.itae, rel=1e-6)
    assert ev.energy == pytest.approx(ref.energy, rel=1e-6)


def test_poor_inversion_warns_and_its_estimate_covers_the_error():
    ref = evaluate(1.5, 0.08, 1.2, 0.8)
    with pytest.warns(AccuracyWarning, match="self-check"):
        ev = evaluate(1.5, 0.08, 1.2, 0.8, settings=ExactSettings(talbot_nodes=8))
    assert ev.error.worst() > ACCURACY_THRESHOLD
    assert abs(ev.itae / ref.itae - 1) <= ev.error.itae
    assert abs(ev.energy / ref.energy - 1) <= ev.error.energy
    with pytest.warns(AccuracyWarning):
        simulate(1.5, 0.08, 1.2, 0.8, settings=ExactSettings(talbot_nodes=8))


def test_folded_estimate_covers_a_truncated_tail():
    # one tail term: the Fourier side is off by ~1e-6 in u, and so is the energy
    ref = evaluate(1.5, 0.08, 1.2, 0.8)
    ev = evaluate(1.5, 0.08, 1.2, 0.8, settings=ExactSettings(tail_terms=1, check_points=1))
    err = abs(ev.energy / ref.energy - 1)
    assert 1e-8 < err <= ev.error.energy


def test_ga_box_is_silent():
    rng = np.random.default_rng(7)
    chi = np.round(np.arange(0.2, 1.81, 0.2), 1)
    with warnings.catch_warnings():
        warnings.simplefilter("error", AccuracyWarning)
        for _ in range(40):
            x = (rng.uniform(0.01, 20), rng.uniform(0.001, 2), rng.uniform(0.01, 1.99),
                 rng.choice(chi))
            ev = evaluate(*x)
            if ev.stable:
                assert ev.error.worst() < ACCURACY_THRESHOLD


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 6, 7, 9, 12, 101, 1002])
def test_simpson_rows_equal_simpson_row_by_row(n):
    from fosp_utils.exact import _simpson as engine_simpson
    from fosp_utils.exact import _simpson_rows

    rng = np.random.default_rng(n)
    f = rng.normal(size=(5, n))
    v, e = _simpson_rows(f, 0.01)
    for i in range(5):
        assert (v[i], e[i]) == engine_simpson(f[i], 0.01)
