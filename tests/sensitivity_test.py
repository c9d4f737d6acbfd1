"""Peak sensitivity: python-control integer-order loops, a dense grid of a fractional loop."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from fosp_utils.models import Design, Plant
from fosp_utils.sensitivity import peak_sensitivities, peak_sensitivity


def integer_loop(kp, ki, chi, plant, model):
    """L = Gc (G + Gp1 - Gp1 Gp2) for lam = 1 and integer orders, as a python-control tf."""
    s = control.tf("s")
    gc = kp + ki / s
    g = plant.K / (plant.T * s + 1) ** int(plant.n)
    gp1 = model.K / (model.T * s + 1) ** int(chi)
    if model == plant:
        return gc * gp1  # G - Gp1 Gp2 = 0 exactly; a tf would keep the cancelling terms
    gm = model.K / (model.T * s + 1) ** int(model.n)
    return gc * (g + gp1 - gm)


@pytest.mark.parametrize("kp, ki, chi, plant, model", [
    (1.0, 0.05, 2, Plant(), None),
    (3.0, 0.1, 2, Plant(), None),
    (1.0, 0.03, 4, Plant(), None),
    (2.0, 0.08, 2, Plant(1.2, 25.0, 4), Plant()),
])
def test_matches_python_control_stability_margin(kp, ki, chi, plant, model):
    L = integer_loop(kp, ki, chi, plant, model or plant)
    assert control.feedback(1, L).poles().real.max() < 0  # a stable case
    got = peak_sensitivity(Design(kp, ki, 1.0, float(chi)), plant=plant, model=model)
    assert got.stable
    # python-control's tf evaluated on a dense grid (its stability_margins, which
    # solves for the extremum, is itself only good to ~1e-4 on these high-order
    # tfs, hence the looser second check).
    w = np.logspace(-4, 1, 300_001)
    brute = np.max(1 / np.abs(1 + L(1j * w)))
    assert got.ms == pytest.approx(brute, rel=1e-7)
    assert got.ms >= brute * (1 - 1e-12)
    sm = control.stability_margins(L)[2]  # min |1 + L|
    assert got.ms == pytest.approx(1 / sm, rel=1e-3)
    assert abs(1 / (1 + L(1j * got.omega))) == pytest.approx(got.ms, rel=1e-9)


def test_without_an_interior_peak_the_supremum_is_the_high_frequency_limit():
    # L = (1 + 0.05/s) / (20 s + 1): |1 + L| > 1 at every frequency
    # (python-control finds no finite minimum), and |S| -> 1 as omega -> inf.
    s = control.tf("s")
    assert math.isinf(control.stability_margins((1 + 0.05 / s) / (20 * s + 1))[2])
    got = peak_sensitivity(1.0, 0.05, 1.0, 1.0)
    assert got.stable and got.ms == 1.0 and math.isinf(got.omega)


def test_fractional_loop_against_a_dense_brute_force_grid():
    kp, ki, lam, chi = 1.0, 0.1, 1.8, 0.8
    w = np.logspace(-4, 1, 400_001)
    s = 1j * w
    # Principal branches, written out here independently of the package.
    L = (kp + ki / s) ** lam / (20 * s + 1) ** chi
    brute = np.max(1 / np.abs(1 + L))
    got = peak_sensitivity(kp, ki, lam, chi)
    assert got.stable
    assert got.ms == pytest.approx(brute, rel=1e-6)
    assert got.ms >= brute * (1 - 1e-12)


def test_unstable_design_has_no_finite_peak_and_tables_follow_the_scalar_function():
    # lam = 1, chi = 4 (no predictor): kp = 20 on 1/(20 s + 1)^4 is far beyond the
    # ultimate gain 4 of that plant, so the loop is unstable.
    bad = peak_sensitivity(20.0, 0.5, 1.0, 4.0)
    assert not bad.stable and math.isinf(bad.ms) and math.isnan(bad.omega)
    table = {"kp": [1.0, 20.0], "ki": [0.05, 0.5], "lam": [1.0, 1.0], "chi": [1.0, 4.0],
             "itae": [1.0, math.inf]}
    checked = peak_sensitivities(table)
    trusted = peak_sensitivities(table, check=False)
    assert checked[0] == trusted[0] == peak_sensitivity(1.0, 0.05, 1.0, 1.0).ms
    assert math.isinf(checked[1]) and math.isinf(trusted[1])
    with pytest.raises(ValueError, match="omega"):
        peak_sensitivity(1.0, 0.05, 1.0, 1.0, omega=[1.0, 0.5, 2.0])
