"""The class study's plants, scaled scenarios, result specs and make target."""

from __future__ import annotations

import re
import shlex
import warnings
from pathlib import Path

import numpy as np
import pytest

from fosp_utils.classstudy import (
    CLASS_CHIS,
    CLASS_ORDERS,
    CLASS_SEEDS,
    class_folder,
    class_plant,
    class_scenario,
    sweep_args,
)
from fosp_utils.scenario import PAPER_SCENARIO

ROOT = Path(__file__).resolve().parent.parent


def test_scaling_rule_is_the_papers_scenario_at_n4_and_proportional_to_n():
    assert class_scenario(4.0) == PAPER_SCENARIO
    # Hand-written values of the rule "times x n/4".
    s = class_scenario(8.0)
    assert (s.t_r, s.t_d, s.t_end, s.r, s.d, s.dt) == (10.0, 1000.0, 2000.0, 1.0, 5.0, 0.125)
    s = class_scenario(3.0)
    assert (s.t_r, s.t_d, s.t_end) == (3.75, 375.0, 750.0)
    # In units of the mean residence time n T the scenario is the same for every plant.
    for n in CLASS_ORDERS:
        s, p = class_scenario(n), class_plant(n)
        assert s.t_d / (p.n * p.T) == pytest.approx(6.25, abs=1e-12)
        assert s.t_end / (p.n * p.T) == pytest.approx(12.5, abs=1e-12)


def test_every_event_is_on_the_grid():
    for n in CLASS_ORDERS:
        s = class_scenario(n)
        for t in (s.t_r, s.t_d, s.t_end):
            k = t / s.dt
            assert k == round(k), (n, t)


def test_off_grid_order_and_bad_order_are_refused():
    with pytest.raises(ValueError, match="n"):
        class_scenario(0.0)
    with pytest.raises(ValueError):
        class_scenario(4.05)  # t_r = 5.0625 s is not a multiple of 1/8 s
    with pytest.raises(ValueError, match="n"):
        class_plant(-1.0)


def test_chi_values_lie_in_the_allowed_range_for_every_plant():
    for n in CLASS_ORDERS:
        assert all(0 < c < min(2.0, n) for c in CLASS_CHIS)
    assert 1.0 in CLASS_CHIS  # the reference of the matched-energy gaps
    assert any(c < 1 for c in CLASS_CHIS) and any(c > 1 for c in CLASS_CHIS)


def test_folders_and_specs():
    from fosp_utils.results import CLASS_SWEEPS

    assert class_folder(4.5) == "class/n4.5" and class_folder(8.0) == "class/n8"
    assert sorted(CLASS_SWEEPS) == sorted(CLASS_ORDERS)
    for n, spec in CLASS_SWEEPS.items():
        jobs = spec.jobs()
        assert len(jobs) == len(CLASS_CHIS) * CLASS_SEEDS
        assert {j.plant.n for j in jobs} == {n} and {j.plant.T for j in jobs} == {20.0}
        assert {j.scenario for j in jobs} == {class_scenario(n)}
        assert spec.make_target == "make sweep-class"


def _make_lines() -> list[list[str]]:
    text = (ROOT / "Makefile").read_text()
    body = text.split("\nsweep-class:", 1)[1].split("\n\n", 1)[0]
    chis = re.search(r"^CLASS_SEEDS = (.*)$", text, re.M).group(1)
    lines = []
    for line in body.splitlines()[1:]:
        words = shlex.split(line.replace("$(CLASS_SEEDS)", chis))
        lines.append(words[words.index("sweep"):])
    return lines


def test_make_target_runs_the_specs_of_the_study():
    """The Makefile's commands are exactly what the loader expects (same jobs, same folders)."""
    lines = _make_lines()
    assert len(lines) == len(CLASS_ORDERS)
    for n, words in zip(CLASS_ORDERS, lines, strict=True):
        out = words[words.index("--out") + 1]
        assert out == f"$(CLASS_OUT)/n{n:g}"
        rest = [w for i, w in enumerate(words) if w != "--out" and words[i - 1] != "--out"
                and not w.startswith("$(")]
        want = sweep_args(n)
        assert sorted(rest) == sorted(want), (n, rest, want)
        assert " ".join(rest) == " ".join(want[:8]) + " " + " ".join(want[8:])


def test_the_engine_is_accurate_at_the_scaled_horizons():
    """No AccuracyWarning and a small self-check for designs across the box, per plant."""
    from fosp_utils import evaluate

    designs = [(0.5, 0.02, 0.8, 0.4), (3.0, 0.2, 1.2, 1.0), (15.0, 1.5, 1.6, 1.6),
               (1.0, 0.05, 1.9, 0.8)]
    for n in (3.0, 8.0):
        for kp, ki, lam, chi in designs:
            with warnings.catch_warnings():
                warnings.simplefilter("error")
                ev = evaluate(kp, ki, lam, chi, plant=class_plant(n), scenario=class_scenario(n))
            if ev.stable:
                assert np.isfinite(ev.itae) and ev.itae > 0


def test_load_class_names_the_make_target(tmp_path):
    from fosp_utils.results import MissingResults, load_class

    with pytest.raises(MissingResults, match="make sweep-class"):
        load_class(3.0, root=tmp_path)
    with pytest.raises(ValueError, match="n must be one of"):
        load_class(4.0, root=tmp_path)
