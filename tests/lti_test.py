"""python-control at the package's edges: loop_frd, closed_loop_frd, Plant.to_tf, to_time_response.

Oracles: python-control's own margins and transfer-function algebra on
integer-order loops, which share no code with the package's exact responses.
"""

from __future__ import annotations

import control
import numpy as np
import pytest

from fosp_utils import Design, Plant, check_stability, closed_loop_frd, loop_frd, simulate
from fosp_utils.approx_sim import simulate_approx
from fosp_utils.baselines import half_rule, simulate_smith
from fosp_utils.lti import TimeResult
from fosp_utils.scenario import Scenario

W = np.logspace(-6, 2, 4001)


@pytest.mark.parametrize(
    "design, plant, model",
    [
        (Design(1.5, 0.08, 1.2, 0.8), Plant(), None),
        (Design(0.5, 0.02, 1.0, 1.4), Plant(n=4.4), Plant()),
        # conditionally stable: a phase crossover below the gain crossover
        (Design(9.641454979055897, 1.766802446134594, 1.8855109766998421, 1.4), Plant(), None),
        (Design(9.629742269537198, 1.5653604091494104, 1.919827958774014, 1.0), Plant(), None),
    ],
)
def test_stability_margins_of_the_frd_agree_with_check_stability(design, plant, model):
    st = check_stability(*design, plant, model)
    gm, pm, _, wpc, wgc, _ = control.stability_margins(loop_frd(design, plant, model, omega=W))
    assert pm == pytest.approx(st.phase_margin_deg, rel=1e-6)
    assert wgc == pytest.approx(st.omega_gc, rel=1e-6)
    if np.isnan(st.gain_margin):
        assert np.isinf(gm)  # python-control reports "no phase crossover" as inf
    else:
        assert gm == pytest.approx(st.gain_margin, rel=1e-5)
        assert wpc == pytest.approx(st.omega_pc, rel=1e-5)


def _integer_loop(kp, ki, plant, model, chi):
    """Closed loop of Fig. 1 for lam = 1 and integer orders, by python-control algebra."""
    s = control.tf("s")
    c = kp + ki / s
    g = plant.to_tf()
    gp1 = model.K / (model.T * s + 1) ** chi
    gp2 = 1 / (model.T * s + 1) ** round(model.n - chi)
    g3 = gp1 * (1 - gp2)
    delta = 1 + c * (g + g3)
    return {"yr": g * c / delta, "yd": g * (1 + c * g3) / delta, "ur": c / delta,
            "ud": -c * g / delta}


@pytest.mark.parametrize("plant, model, chi", [
    (Plant(), None, 4), (Plant(), None, 1), (Plant(K=1.3, T=18.0, n=3.0), Plant(), 2),
])
def test_closed_loop_maps_match_python_control_for_integer_orders(plant, model, chi):
    w = np.logspace(-4, 1, 40)
    ref = _integer_loop(0.4, 0.015, plant, plant if model is None else model, chi)
    frd = closed_loop_frd(Design(0.4, 0.015, 1.0, float(chi)), plant, model, omega=w)
    assert frd.ninputs == 2 and frd.noutputs == 2
    for (i, j), name in np.ndenumerate(np.array([["yr", "yd"], ["ur", "ud"]])):
        expected = ref[name](1j * w)
        got = frd.frdata[i, j]
        assert np.allclose(got, expected, rtol=1e-9, atol=1e-12), name
        one = closed_loop_frd(Design(0.4, 0.015, 1.0, float(chi)), plant, model, omega=w, map=name)
        assert np.array_equal(one.frdata[0, 0], got)


def test_loop_frd_is_c_times_g_without_predictor():
    w = np.logspace(-3, 1, 30)
    s = control.tf("s")
    L = (0.4 + 0.015 / s) * Plant().to_tf()
    got = loop_frd(0.4, 0.015, 1.0, 4.0, omega=w).frdata[0, 0]
    assert np.allclose(got, L(1j * w), rtol=1e-12)


@pytest.mark.parametrize("omega", [[1.0], [2.0, 1.0], [0.0, 1.0], "x", [[1.0, 2.0]]])
def test_bad_omega_is_refused(omega):
    with pytest.raises(ValueError, match="^omega must"):
        loop_frd(Design(1.0, 0.1, 1.0, 1.0), omega=omega)


def test_bad_map_is_refused():
    with pytest.raises(ValueError, match="^map must"):
        closed_loop_frd(Design(1.0, 0.1, 1.0, 1.0), map="yy")


@pytest.mark.parametrize("plant", [Plant(), Plant(K=-2.0, T=3.0, n=2), Plant(n=1.0)])
def test_to_tf_matches_the_exact_response(plant):
    s = 1j * np.logspace(-3, 2, 25)
    tf = plant.to_tf()
    assert isinstance(tf, control.TransferFunction)
    assert np.allclose(tf(s), plant.response(s), rtol=1e-12)


def test_to_tf_refuses_a_fractional_order():
    with pytest.raises(ValueError, match=r"^n must be an integer .* irrational"):
        Plant(n=4.4).to_tf()


SHORT = Scenario(t_r=5.0, t_d=50.0, t_end=100.0)


def test_response_to_time_response():
    resp = simulate(Design(1.5, 0.08, 1.2, 0.8), scenario=SHORT)
    tr = resp.to_time_response()
    assert isinstance(tr, control.TimeResponseData)
    assert np.array_equal(tr.time, resp.t)
    assert np.array_equal(tr.outputs[0], resp.y) and np.array_equal(tr.outputs[1], resp.u)
    assert np.array_equal(tr.inputs[0], resp.r) and np.array_equal(tr.inputs[1], resp.d)
    assert tr.output_labels == ["y", "u"] and tr.input_labels == ["r", "d"]


def test_every_result_has_the_same_shape():
    design = Design(1.5, 0.08, 1.2, 0.8)
    results = [simulate(design, scenario=SHORT), simulate_approx(design, scenario=SHORT)]
    for res in results:
        assert res.t.shape == res.y.shape == res.u.shape
        assert np.isfinite(res.itae) and np.isfinite(res.energy)
        tr = res.to_time_response()
        assert tr.outputs.shape == (2, res.t.size) and tr.input_labels == ["r", "d"]
        assert np.array_equal(tr.inputs[1], SHORT.disturbance(res.t))
    batch = simulate_smith([0.3, 0.4], [0.01, 0.012], model=half_rule(Plant()), scenario=SHORT)
    for res in (*results, batch):
        assert isinstance(res, TimeResult)
        for name in ("t", "y", "u", "r", "d", "itae", "energy"):
            assert getattr(res, name) is not None, (type(res).__name__, name)
        assert np.array_equal(res.r, SHORT.reference(res.t))
        assert np.array_equal(res.d, SHORT.disturbance(res.t))
    tr = batch.to_time_response()
    assert tr.outputs.shape == (2, 2, batch.t.size) and tr.ntraces == 2
    assert np.array_equal(tr.outputs[0, 1], batch.y[1])
    assert tr.input_labels == ["r", "d"] and tr.inputs.shape == (2, 2, batch.t.size)
    assert np.array_equal(tr.inputs[1, 0], SHORT.disturbance(batch.t))
    assert not isinstance(object(), TimeResult)
