"""Exact simulator against mpmath inversion (25 digits) and terminal values."""

import numpy as np
import pytest
from _oracles import mp_maps, mp_objectives, scenario_signals
from hypothesis import given, settings
from hypothesis import strategies as st

from fosp_utils import ExactSettings, Plant, Scenario, evaluate, simulate

# (kp, ki, lam, chi, plant, model): spans lam, chi in (0, 2), a thin-layer
# design (large kp^lam with chi < 1) and a plant/model mismatch.
CASES = {
    "integer-pi": (0.5, 0.02, 1.0, 0.8, Plant(), None),
    "thin-layer": (20.0, 2.0, 1.8, 0.2, Plant(), None),
    "low-lambda": (2.0, 0.1, 0.5, 1.5, Plant(), None),
    "mid": (5.0, 0.5, 1.2, 0.6, Plant(), None),
    "small-orders": (1.0, 0.05, 0.3, 0.3, Plant(), None),
    "mismatch": (1.0, 0.05, 1.1, 0.8, Plant(1.2, 22.0, 4.4), Plant()),
}
TIMES = [5.5, 6.0, 7.0, 7.125, 30.0, 200.0, 499.0, 501.0, 502.5, 520.0, 900.0, 1000.0]


def blocks_for(kp, ki, lam, chi, plant, model):
    model = plant if model is None else model
    return mp_maps(kp, ki, lam, chi, plant.K, plant.T, plant.n, model.K, model.T, model.n)


@pytest.mark.slow
@pytest.mark.parametrize("name", CASES)
def test_pointwise_against_mpmath(name):
    kp, ki, lam, chi, plant, model = CASES[name]
    resp = simulate(kp, ki, lam, chi, plant=plant, model=model)
    blocks = blocks_for(*CASES[name])
    dt = resp.scenario.dt
    for t in TIMES:
        j = round(t / dt)
        y_ref, u_ref = scenario_signals(blocks, t)
        assert abs(resp.y[j] - y_ref) < 1e-6, (t, resp.y[j], y_ref)
        assert abs(resp.u[j] - u_ref) < 1e-6, (t, resp.u[j], u_ref)
    # The self-check sees errors of the same size as the real ones.
    assert resp.error.y < 1e-6 and resp.error.u < 1e-6


@pytest.mark.slow
@pytest.mark.parametrize("name", ["thin-layer", "mismatch"])
def test_objectives_against_mpmath(name):
    kp, ki, lam, chi, plant, model = CASES[name]
    ev = evaluate(kp, ki, lam, chi, plant=plant, model=model)
    j1, j2 = mp_objectives(blocks_for(*CASES[name]))
    assert ev.stable
    assert ev.itae == pytest.approx(j1, rel=1e-4)
    assert ev.energy == pytest.approx(j2, rel=1e-4)
    assert ev.error.itae < 1e-5 and ev.error.energy < 1e-5


def test_thin_layer_energy_needs_the_graded_rule():
    # u falls from kp^lam ~ 219 like t^-chi within nanoseconds; a plain
    # trapezoid on the output grid misses that layer by far more than 1e-4.
    from fosp_utils.metrics import energy

    resp = simulate(20.0, 2.0, 1.8, 0.2)
    naive = energy(resp.t, resp.u)
    assert abs(naive - resp.energy) / resp.energy > 1e-3


def test_jump_and_terminal_values():
    kp, ki, lam = 1.0, 0.05, 1.0
    resp = simulate(kp, ki, lam, 0.8, plant=Plant(2.0, 20.0, 4.0))
    sc = resp.scenario
    j_r, j_d = round(sc.t_r / sc.dt), round(sc.t_d / sc.dt)
    assert resp.u[j_r - 1] == 0.0 and resp.u[j_r] == pytest.approx(kp**lam)
    assert resp.y[j_d - 1] == pytest.approx(1.0, abs=1e-4)  # Eq. (7): no static error
    assert resp.u[j_d - 1] == pytest.approx(1 / 2.0, abs=1e-4)
    assert resp.y[-1] == pytest.approx(1.0, abs=1e-3)  # Eq. (9): full recovery
    assert resp.u[-1] == pytest.approx(1 / 2.0 - 5.0, abs=1e-2)
    late = np.abs(resp.y[j_d + 2000 :] - 1.0)
    assert np.all(np.diff(late[::400]) < 0)  # still converging, monotonically


def test_settings_do_not_change_the_answer():
    a = evaluate(5.0, 0.5, 1.2, 0.6)
    b = evaluate(5.0, 0.5, 1.2, 0.6, settings=ExactSettings(t_short=4.0, talbot_nodes=28))
    c = evaluate(5.0, 0.5, 1.2, 0.6, scenario=Scenario(dt=1 / 32))
    for other in (b, c):
        assert other.itae == pytest.approx(a.itae, rel=1e-7)
        assert other.energy == pytest.approx(a.energy, rel=1e-6)


def test_configurable_scenario():
    sc = Scenario(t_r=10.0, r=2.0, t_d=300.0, d=-1.0, t_end=600.0, dt=0.25)
    resp = simulate(1.0, 0.05, 1.0, 1.0, scenario=sc)
    assert resp.t[-1] == 600.0 and resp.t.size == 2401
    y_ref, u_ref = scenario_signals(mp_maps(1.0, 0.05, 1.0, 1.0), 350.0, 10.0, 2.0, 300.0, -1.0)
    assert resp.y[1400] == pytest.approx(y_ref, abs=1e-6)
    assert resp.u[1400] == pytest.approx(u_ref, abs=1e-6)


def test_deterministic_bit_for_bit():
    a = simulate(3.0, 0.3, 1.4, 0.4)
    b = simulate(3.0, 0.3, 1.4, 0.4)
    assert np.array_equal(a.y, b.y) and np.array_equal(a.u, b.u) and a.itae == b.itae


def test_unstable_design_scores_inf():
    ev = evaluate(5.0, 0.5, 1.9, 1.9)
    assert not ev.stable
    assert ev.itae == np.inf and ev.energy == np.inf
    resp = simulate(5.0, 0.5, 1.9, 1.9)
    assert not resp.stable and np.all(np.isnan(resp.y))


def test_metrics_of_a_known_response():
    m = evaluate(0.5, 0.02, 1.0, 0.8).metrics
    assert m.overshoot >= 0 and 0 < m.settling_time < 495
    assert m.peak_deviation > 0.5 and 0 < m.recovery_time < 500


@pytest.mark.parametrize(
    "args, kwargs, name",
    [((0.0, 0.1, 1.0, 1.0), {}, "kp"), ((1.0, -0.1, 1.0, 1.0), {}, "ki"),
     ((1.0, 0.1, 2.0, 1.0), {}, "lam"), ((1.0, 0.1, 0.0, 1.0), {}, "lam"),
     ((1.0, 0.1, 1.0, 0.0), {}, "chi"), ((1.0, 0.1, 1.0, 4.5), {}, "chi"),
     ((1.0, 0.1, 1.0, 3.5), {"model": Plant(n=3.0)}, "chi"),
     ((np.nan, 0.1, 1.0, 1.0), {}, "kp"), ((1.0, np.inf, 1.0, 1.0), {}, "ki"),
     ((1.0, 0.1, 1.0, 1.0), {"method": "simulink"}, "method"),
     ((1.0, 0.1, 1.0, 1.0), {"plant": "G"}, "plant")],
)
def test_bad_input_names_the_parameter(args, kwargs, name):
    with pytest.raises(ValueError, match=rf"^{name} must"):
        evaluate(*args, **kwargs)


@settings(max_examples=60, deadline=None)
@given(
    t_r=st.sampled_from([0.0, 5.0, 5.1, -1.0]),
    t_d=st.sampled_from([1.0, 500.0, 3.0]),
    t_end=st.sampled_from([1000.0, 400.0, 900.0]),
    dt=st.sampled_from([0.125, 0.0, -0.5, 0.3]),
)
def test_scenario_validation(t_r, t_d, t_end, dt):
    ok = dt > 0 and t_r >= 0 and t_d >= t_r and t_end > t_d
    if ok:
        ok = all(abs(v / dt - round(v / dt)) < 1e-9 * max(1, v / dt) for v in (t_r, t_d, t_end))
    if ok:
        Scenario(t_r=t_r, t_d=t_d, t_end=t_end, dt=dt)
    else:
        with pytest.raises(ValueError, match=r"^(t_r|t_d|t_end|dt)"):
            Scenario(t_r=t_r, t_d=t_d, t_end=t_end, dt=dt)


def test_events_closer_than_t_short_are_refused():
    with pytest.raises(ValueError, match="closer than t_short"):
        simulate(1.0, 0.1, 1.0, 1.0, scenario=Scenario(t_r=5.0, t_d=6.0))


# --------------------------------------------------------------------------- public API forms

from fosp_utils import ApproxSettings, Design  # noqa: E402

SHORT_API = Scenario(t_r=5.0, t_d=50.0, t_end=100.0)


def _same(a, b):
    """Every float of two Evaluations equal (==), NaN where both are NaN."""
    fa = [a.itae, a.energy, *a.error, *a.stability[:-1]] + ([] if a.metrics is None else
                                                           list(vars(a.metrics).values()))
    fb = [b.itae, b.energy, *b.error, *b.stability[:-1]] + ([] if b.metrics is None else
                                                           list(vars(b.metrics).values()))
    assert a.stable == b.stable and len(fa) == len(fb)
    for x, y in zip(fa, fb, strict=True):
        assert x == y or (np.isnan(x) and np.isnan(y))


def test_readme_form_and_design_form_give_the_same_floats():
    plant = Plant(K=1.0, T=20.0, n=4.0)
    old = evaluate(1.5, 0.08, 1.2, 0.8, plant=plant, model=None, method="exact")
    new = evaluate(Design(1.5, 0.08, 1.2, 0.8), plant=plant, model=None, method="exact")
    kw = evaluate(kp=1.5, ki=0.08, lam=1.2, chi=0.8, plant=plant)
    pos = evaluate(1.5, 0.08, 1.2, 0.8, plant)
    for other in (new, kw, pos):
        _same(old, other)
    # the README's printed figures
    assert (old.stable, round(old.itae), round(old.energy)) == (True, 227032, 7058)


def test_design_form_with_mismatch_and_approx_route():
    d = Design(1.5, 0.08, 1.2, 0.8)
    a = simulate(d, Plant(n=4.4), Plant(), scenario=SHORT_API)
    b = simulate(1.5, 0.08, 1.2, 0.8, plant=Plant(n=4.4), model=Plant(), scenario=SHORT_API)
    assert np.array_equal(a.y, b.y) and np.array_equal(a.u, b.u)
    assert a.design == d and a.model == Plant()
    st_ = ApproxSettings(order=2)
    _same(evaluate(d, method="approx", approx_settings=st_, scenario=SHORT_API),
          evaluate(*d, method="approx", approx_settings=st_, scenario=SHORT_API))


def test_options_after_plant_and_model_are_keyword_only():
    with pytest.raises(ValueError, match="at most 2 positional"):
        evaluate(Design(1.0, 0.1, 1.0, 1.0), Plant(), None, "exact")
    with pytest.raises(ValueError, match="both by position and by keyword"):
        evaluate(Design(1.0, 0.1, 1.0, 1.0), Plant(), plant=Plant())
    with pytest.raises(ValueError, match="Design and also"):
        evaluate(Design(1.0, 0.1, 1.0, 1.0), kp=2.0)
    with pytest.raises(ValueError, match="takes design="):
        evaluate(1.0, 0.1)


@pytest.mark.parametrize(
    "kwargs, name",
    [({"settings": "x"}, "settings"), ({"approx_settings": "fit"}, "approx_settings"),
     ({"scenario": None}, "scenario"), ({"model": 4.0}, "model"), ({"method": 1}, "method")],
)
def test_bad_option_types_name_the_parameter(kwargs, name):
    with pytest.raises(ValueError, match=rf"^{name} must"):
        evaluate(Design(1.0, 0.1, 1.0, 1.0), **kwargs)


@pytest.mark.parametrize(
    "value",
    ["1.5", b"1.5", True, np.bool_(True), 1 + 0j, np.complex128(1.0), None, 10**400,
     np.str_("1.5"), np.array([1.0]), [1.0]],
)
@pytest.mark.parametrize("position", range(4))
def test_non_real_inputs_are_refused(value, position):
    args = [1.5, 0.08, 1.2, 0.8]
    args[position] = value
    name = ("kp", "ki", "lam", "chi")[position]
    with pytest.raises(ValueError, match=rf"^{name} must"):
        evaluate(*args)


@pytest.mark.parametrize("value", [np.float32(1.5), np.int64(1), np.array(1.5), 1])
def test_numpy_reals_and_0d_arrays_are_accepted(value):
    ev = evaluate(value, 0.08, 1.2, 0.8, scenario=SHORT_API)
    ref = evaluate(float(value), 0.08, 1.2, 0.8, scenario=SHORT_API)
    _same(ev, ref)


def test_scenario_without_a_step_is_refused():
    with pytest.raises(ValueError, match="^r and d are both 0"):
        Scenario(r=0, d=0)
    Scenario(r=0.0, d=5.0)  # a disturbance alone is a valid scenario


@pytest.mark.parametrize("field", ["t_r", "r", "t_d", "d", "t_end", "dt"])
@pytest.mark.parametrize("value", ["5", True, None, 1j, 10**400])
def test_every_scenario_field_is_checked(field, value):
    with pytest.raises(ValueError, match=rf"^{field} must"):
        Scenario(**{field: value})


@pytest.mark.parametrize(
    "kwargs, name",
    [({"method": "pade"}, "method"), ({"method": 3}, "method"), ({"wb": "1e-5"}, "wb"),
     ({"wh": True}, "wh"), ({"wb": 10.0, "wh": 1.0}, "wh"), ({"order": 2.0}, "order"),
     ({"order": True}, "order"), ({"order": 0}, "order"), ({"wb": None}, "wb")],
)
def test_every_approx_setting_is_checked(kwargs, name):
    with pytest.raises(ValueError, match=rf"^{name} must"):
        ApproxSettings(**kwargs)
