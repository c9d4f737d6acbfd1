"""Tests of fosp_utils.indices on hand-made signals with known indices."""

from __future__ import annotations

import numpy as np
import pytest

from fosp_utils.indices import response_indices
from fosp_utils.scenario import Scenario

SC = Scenario(t_r=5.0, r=1.0, t_d=50.0, d=5.0, t_end=100.0, dt=0.5)


def _signals():
    t = SC.time()
    # y: ramp from the step, reaching 1 at t = 25, overshoot to 1.2 at t = 30, back to 1
    y = np.interp(t, [0, 5, 25, 30, 35, 50, 60, 100], [0, 0, 1, 1.2, 1, 1, 1.7, 1.1])
    # u: jumps to 3 at the step, then a triangle between the steps, and a ramp after the load
    u = np.interp(t, [0, 4.999, 5, 20, 35, 50, 100], [0, 0, 3, 4, 3, 3, -2])
    return t, y, u


def test_hand_made_response():
    t, y, u = _signals()
    ind = response_indices(t, y, u, SC)
    assert ind.rise_time_90 == pytest.approx(18.0)            # y = 0.9 at t = 23
    assert ind.overshoot == pytest.approx(0.2)
    assert ind.peak_deviation == pytest.approx(0.7)           # y = 1.7 at t = 60
    assert ind.final_error == pytest.approx(0.1)
    # between the steps (samples 5.5 .. 49.5): 3.0333 -> 4 -> 3 -> 3, travel 0.9667 + 1
    assert ind.tv_tracking == pytest.approx((4 - u[t == 5.5][0]) + 1.0)
    # after the load (samples 50.5 .. 100): monotone ramp from u(50.5) to -2
    assert ind.tv_disturbance == pytest.approx(u[t == 50.5][0] + 2.0)


def test_never_reaching_90_percent_is_infinite():
    t = SC.time()
    ind = response_indices(t, 0.5 * (t > 5), np.zeros_like(t), SC)
    assert ind.rise_time_90 == np.inf and ind.overshoot == 0.0


def test_negative_set_point():
    sc = Scenario(t_r=5.0, r=-2.0, t_d=50.0, d=0.0, t_end=100.0, dt=0.5)
    t = sc.time()
    y = np.interp(t, [0, 5, 15, 100], [0, 0, -2, -2])          # -1.8 reached at t = 14
    ind = response_indices(t, y, np.zeros_like(t), sc)
    assert ind.rise_time_90 == pytest.approx(9.0)
    assert ind.final_error == pytest.approx(0.0)


def test_agrees_with_a_plain_loop():
    t, y, u = _signals()
    ind = response_indices(t, y, u, SC)
    track = [k for k in range(len(t)) if SC.t_r < t[k] < SC.t_d]
    tv = sum(abs(u[k + 1] - u[k]) for k in track[:-1])
    assert ind.tv_tracking == pytest.approx(tv, rel=1e-14)


def test_bad_input():
    t, y, u = _signals()
    with pytest.raises(ValueError, match="equal length"):
        response_indices(t, y[:-1], u, SC)
    with pytest.raises(ValueError, match="scenario.r"):
        response_indices(t, y, u, Scenario(r=0.0))


def test_simulated_response_matches_plain_formulas():
    # the formulas chapter 4 wrote out by hand, on a real exact response
    from fosp_utils import simulate

    r = simulate(1.5, 0.08, 1.2, 0.8)
    t, y, u = r.t, r.y, r.u
    track, load = (t > 5) & (t < 500), t > 500
    ind = response_indices(t, y, u)
    assert ind.rise_time_90 == t[track][np.argmax(y[track] >= 0.9)] - 5
    assert ind.overshoot == pytest.approx(max(0.0, y[track].max() - 1), abs=1e-9)
    assert ind.peak_deviation == pytest.approx(np.abs(y[load] - 1).max(), rel=1e-12)
    assert ind.final_error == abs(y[-1] - 1)
    assert ind.tv_tracking == pytest.approx(np.abs(np.diff(u[track])).sum(), rel=1e-12)
    assert ind.tv_disturbance == pytest.approx(np.abs(np.diff(u[load])).sum(), rel=1e-12)
