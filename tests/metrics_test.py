"""Performance indices against python-control's step_info and hand-computed cases."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from fosp_utils.metrics import (
    StepMetrics,
    energy,
    itae,
    step_metrics,
    step_metrics_batch,
    trapezoid,
)
from fosp_utils.scenario import Scenario

SC = Scenario()  # step 1 at 5 s, load 5 at 500 s, 1000 s, dt = 1/8
T = SC.time()


def _second_order(zeta: float, wn: float, t: np.ndarray) -> np.ndarray:
    sys = control.tf([wn**2], [1.0, 2 * zeta * wn, wn**2])
    return control.forced_response(sys, t, np.ones_like(t)).outputs


@pytest.mark.parametrize("zeta, wn", [(0.3, 0.1), (0.7, 0.05), (1.2, 0.2)])
@pytest.mark.parametrize("r", [1.0, -2.0])
def test_tracking_indices_agree_with_step_info(zeta, wn, r):
    tr = (T >= SC.t_r) & (T <= SC.t_d)
    tau = T[tr] - SC.t_r
    y = np.zeros_like(T)
    y[tr] = r * _second_order(zeta, wn, tau)
    y[T > SC.t_d] = r
    sc = Scenario(r=r)
    m = step_metrics(T, y, sc)
    info = control.step_info(y[tr], tau, final_output=r, SettlingTimeThreshold=0.02)
    assert m.overshoot == pytest.approx(info["Overshoot"], rel=1e-12, abs=1e-12)
    assert m.settling_time == pytest.approx(info["SettlingTime"], rel=1e-12)
    if zeta < 1:  # closed form of the peak of a second-order step
        assert m.overshoot == pytest.approx(
            100 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2)), rel=1e-4)
    else:
        assert m.overshoot == 0.0


def test_disturbance_indices_by_hand():
    # y = r + 0.5 exp(-(t - t_d)/10) after the load: the peak is at t_d, and the
    # error is inside 2 % of r once 0.5 exp(-tau/10) <= 0.02, tau = 10 ln 25.
    y = np.where(T >= SC.t_r, 1.0, 0.0)
    after = T >= SC.t_d
    y[after] += 0.5 * np.exp(-(T[after] - SC.t_d) / 10.0)
    m = step_metrics(T, y, SC)
    assert m.peak_deviation == 0.5
    tau = 10.0 * math.log(25.0)
    assert tau <= m.recovery_time < tau + SC.dt
    # exact integral plus the trapezoid's leading error dt^2/12 (f'(end) - f'(0))
    expected = 5.0 * (1 - math.exp(-50.0)) + SC.dt**2 / 12 * 0.05
    assert m.iae_disturbance == pytest.approx(expected, rel=1e-8)


def test_never_settling_is_inf():
    y = np.where(T >= SC.t_r, 0.5, 0.0)   # stuck at half the set point
    m = step_metrics(T, y, SC)
    assert m.settling_time == math.inf and m.recovery_time == math.inf
    assert m.iae_tracking == pytest.approx(0.5 * (SC.t_d - SC.t_r))


def test_itae_and_energy_by_hand():
    # y = 0: |r - y| t = t on [t_r, t_end]; its integral is (t_end^2 - t_r^2)/2.
    # The right-continuous step costs the trapezoid half a cell at t_r.
    exact = (SC.t_end**2 - SC.t_r**2) / 2
    assert itae(T, np.zeros_like(T), SC) == pytest.approx(exact, rel=1e-6)
    assert energy(T, np.full_like(T, 2.0)) == 4.0 * SC.t_end
    x = np.linspace(0.0, 1.0, 101)
    assert trapezoid(x**2, 0.01) == pytest.approx(1 / 3 + 0.01**2 / 6, rel=1e-12)
    assert trapezoid(np.array([3.0]), 0.1) == 0.0


def test_bad_band_is_refused():
    with pytest.raises(ValueError, match="^band must"):
        step_metrics(T, np.zeros_like(T), SC, band=1.5)


def _masked_step_metrics(t, y, scenario, band=0.02):
    """step_metrics as first written: boolean masks and copies, one response."""
    def settle(tt, err, tol, t0):
        outside = np.flatnonzero(np.abs(err) > tol)
        if outside.size == 0:
            return 0.0
        last = outside[-1]
        return float("inf") if last == err.size - 1 else float(tt[last + 1] - t0)

    dt = float(t[1] - t[0])
    e = scenario.reference(t) - y
    tol = band * abs(scenario.r)
    tr = (t >= scenario.t_r) & (t <= scenario.t_d)
    td = t >= scenario.t_d
    e_tr, e_td = e[tr], e[td]
    overshoot = max(0.0, float(np.max(-np.sign(scenario.r) * e_tr)) / abs(scenario.r) * 100.0)
    return StepMetrics(trapezoid(np.abs(e_tr), dt), overshoot,
                       settle(t[tr], e_tr, tol, scenario.t_r), trapezoid(np.abs(e_td), dt),
                       float(np.max(np.abs(e_td))),
                       settle(t[td], e_td, tol, scenario.t_d))


def test_batch_equals_one_by_one_and_the_masked_form_bit_for_bit():
    rng = np.random.default_rng(3)
    ys = [np.where(T >= SC.t_r, 1.0, 0.0) + a * rng.normal(size=T.size)
          for a in (0.0, 1e-3, 0.01, 0.3)]
    got = step_metrics_batch(T, ys, SC)
    for y, m in zip(ys, got, strict=True):
        assert m == step_metrics(T, y, SC) == _masked_step_metrics(T, y, SC)
