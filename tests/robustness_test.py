"""Tests of fosp_utils.robustness."""

from __future__ import annotations

import numpy as np
import pytest

from fosp_utils import Plant, evaluate
from fosp_utils.robustness import plant_grid, robustness_table
from fosp_utils.stability import check_stability


def test_plant_grid_order_and_values():
    grid = plant_grid(Plant(), n=(3.5, 4.5), K_factor=(0.8, 1.2), T_factor=(1.0,))
    assert [(p.n, p.K, p.T) for p in grid] == [
        (3.5, 0.8, 20.0), (3.5, 1.2, 20.0), (4.5, 0.8, 20.0), (4.5, 1.2, 20.0)]
    assert plant_grid(Plant(n=3.0)) == [Plant(n=3.0)]


@pytest.mark.parametrize("design", [(0.5, 0.02, 1.0, 0.8), (2.0, 0.1, 1.4, 0.4),
                                    (1.0, 0.05, 0.7, 1.6)])
def test_nominal_plant_equals_nominal_evaluate(design):
    tab = robustness_table(*design, plants=[Plant()])
    ev = evaluate(*design)
    assert tab.itae[0] == pytest.approx(ev.itae, rel=1e-12)
    assert tab.energy[0] == pytest.approx(ev.energy, rel=1e-12)
    assert tab.itae_ratio[0] == pytest.approx(1.0, rel=1e-12)
    st = check_stability(*design, Plant())
    assert tab.stable[0] == st.stable
    assert tab.phase_margin_deg[0] == pytest.approx(st.phase_margin_deg, rel=1e-9, nan_ok=True)


@pytest.mark.parametrize("plant", [Plant(K=1.2), Plant(T=16.0), Plant(n=4.5), Plant(n=3.5)])
def test_no_predictor_mismatch_is_plain_loop_on_real_plant(plant):
    # chi = nm: G3 = 0 whatever the model, so the loop is the PI on the real
    # plant alone; the perfect-model branch of the simulator computes that
    # without any mismatch algebra.
    kp, ki = 0.3, 0.01
    tab = robustness_table(kp, ki, 1.0, 4.0, plants=[plant])
    ev = evaluate(kp, ki, 1.0, plant.n, plant=plant)
    assert tab.itae[0] == pytest.approx(ev.itae, rel=1e-9)
    assert tab.energy[0] == pytest.approx(ev.energy, rel=1e-9)


def test_unstable_plant_scores_inf():
    # Large gain and a slower real plant: the loop without prediction goes unstable.
    tab = robustness_table(0.8, 0.03, 1.0, 4.0, plants=[Plant(), Plant(K=1.5, n=4.5)])
    assert tab.stable.tolist() == [True, False]
    assert np.isinf(tab.itae[1]) and np.isinf(tab.energy_ratio[1])
    assert tab.column("n").tolist() == [4.0, 4.5]


def test_bad_arguments():
    with pytest.raises(ValueError, match="at least one"):
        robustness_table(0.5, 0.02, 1.0, 0.8, plants=[])
    with pytest.raises(ValueError, match="name"):
        robustness_table(0.5, 0.02, 1.0, 0.8, plants=[Plant()]).column("x")


def test_design_form_gives_the_same_table():
    from fosp_utils import Design, Scenario

    sc = Scenario(t_r=5.0, t_d=50.0, t_end=100.0)
    plants = plant_grid(Plant(), n=(3.8, 4.2))
    a = robustness_table(1.0, 0.05, 1.1, 0.8, plants=plants, scenario=sc)
    b = robustness_table(Design(1.0, 0.05, 1.1, 0.8), plants, scenario=sc)
    for name in ("itae", "energy", "stable", "phase_margin_deg", "gain_margin"):
        assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=name != "stable")
    with pytest.raises(ValueError, match="^plants must be given"):
        robustness_table(Design(1.0, 0.05, 1.1, 0.8))
    with pytest.raises(ValueError, match="^plants must hold"):
        robustness_table(Design(1.0, 0.05, 1.1, 0.8), plants=[4.0])
