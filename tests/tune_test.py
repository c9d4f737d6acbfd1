"""Tests of fosp_utils.tune and the ``tune`` command.

Oracles: the choice rules are re-derived by brute force over the points
(no package code); the reported objectives are re-computed with
``fosp_utils.evaluate`` and the identification with ``fosp_utils.identify``,
the functions the report's contract names; the result files are read as
plain JSON.
"""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from fosp_utils import Plant, Scenario, evaluate, identify
from fosp_utils.__main__ import main
from fosp_utils.cli_identify import read_step_test
from fosp_utils.experiment import OBJECTIVES
from fosp_utils.tune import (
    ConfigError,
    best_under_budget,
    knee_index,
    load_config,
    parse_config,
    tune,
)

REPO = Path(__file__).resolve().parent.parent
STEP_TEST = REPO / "data" / "step_test.csv"

SMALL = """
[plant]
K = 2.0
T = 10.0
n = 3.5
[scenario]
t_r = 5.0
r = 1.0
t_d = 300.0
d = 2.0
t_end = 600.0
[search]
chi = [0.8, 1.6]
engine = "nsga2"
pop = 8
gens = 1
seeds = 1
objective = "paper"
"""


def _write(tmp_path: Path, text: str, name: str = "cfg.toml") -> Path:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


# ---------------------------------------------------------------------------
# choice rules against brute force


def _knee_brute(f1, f2):
    """Slow reference: non-dominated points, min-max normalised, farthest from the chord."""
    pts = list(zip(f1, f2, strict=True))
    nd = [i for i, (a, b) in enumerate(pts)
          if not any((c <= a and d <= b) and (c < a or d < b) for c, d in pts)]
    xs = [pts[i][0] for i in nd]
    ys = [pts[i][1] for i in nd]
    x0, x1, y0, y1 = min(xs), max(xs), min(ys), max(ys)
    norm = {i: ((pts[i][0] - x0) / (x1 - x0), (pts[i][1] - y0) / (y1 - y0)) for i in nd}
    a = min(nd, key=lambda i: norm[i][0])   # smallest f1: the top-left extreme
    b = min(nd, key=lambda i: norm[i][1])   # smallest f2: the bottom-right extreme
    (ax, ay), (bx, by) = norm[a], norm[b]
    length = math.hypot(bx - ax, by - ay)

    def dist(i):  # distance below the chord (towards the origin)
        px, py = norm[i]
        # line: points p with cross((b - a), (p - a)) = 0; sign chosen so that (0, 0) is positive
        cross = (bx - ax) * (py - ay) - (by - ay) * (px - ax)
        return -cross / length

    best = max(dist(i) for i in nd)
    return min((i for i in nd if abs(dist(i) - best) < 1e-9), key=lambda i: pts[i][0])


def test_knee_hand_example():
    # A convex front with an obvious corner at (2, 2); (3, 3) is dominated.
    f1 = [0.0, 2.0, 10.0, 3.0, 1.0]
    f2 = [10.0, 2.0, 0.0, 3.0, 6.0]
    assert knee_index(f1, f2) == 1


def test_knee_of_a_concave_front_is_the_smallest_f1_extreme():
    x = np.linspace(0, 1, 9)
    f1, f2 = x, np.sqrt(1 - x**2)          # quarter circle bulging away from the origin
    assert knee_index(f1[::-1], f2[::-1]) == 8
    assert _knee_brute(list(f1), list(f2)) == 0


@pytest.mark.parametrize("seed", range(6))
def test_knee_matches_brute_force(seed):
    rng = np.random.default_rng(seed)
    x = rng.uniform(0, 1, 40)
    f1 = 1e5 * (1 + 3 * x) + rng.uniform(0, 1e4, 40)   # mixed scales, dominated points too
    f2 = 3e3 * (1 + 1 / (0.1 + x)) + rng.uniform(0, 500, 40)
    assert knee_index(f1, f2) == _knee_brute(f1, f2)


def test_budget_matches_brute_force():
    rng = np.random.default_rng(3)
    itae = rng.uniform(1e5, 4e5, 50)
    energy = rng.uniform(5e3, 9e3, 50)
    itae[4], energy[7] = math.inf, math.inf
    for budget in (5500.0, 6000.0, 7777.0, 1e9):
        ok = [i for i in range(50) if math.isfinite(itae[i]) and energy[i] <= budget]
        assert best_under_budget(itae, energy, budget) == min(ok, key=lambda i: itae[i])
    with pytest.raises(ValueError, match="energy_budget = 100.*smallest energy found is"):
        best_under_budget(itae, energy, 100.0)


# ---------------------------------------------------------------------------
# configuration errors: status 2, one line naming the key and the range

BAD = [
    ('[plant]\nK = 1.0\nT = 1.0\nn = 3.0\n[extra]\na = 1\n', "'extra'.*allowed tables"),
    ('[plant]\nK = 1.0\nT = 1.0\nn = 3.0\nfoo = 1\n', r"\[plant\] has an unknown key 'foo'"),
    ('[plant]\nK = "1"\nT = 1.0\nn = 3.0\n', r"\[plant\] K must be a number"),
    ('[plant]\nK = 0.0\nT = 1.0\nn = 3.0\n', r"\[plant\] K must be a finite non-zero"),
    ('[plant]\nK = 1.0\nT = -1.0\nn = 3.0\n', r"\[plant\] T must be in \(0, inf\]"),
    ('[plant]\nK = 1.0\nT = 1.0\nn = 0\n', r"\[plant\] n must be in \(0, inf\]"),
    ('[plant]\nK = 1.0\nT = 1.0\nn = 3.0\nL = 2.0\n', r"\[plant\] L must be 0.*dead time"),
    ('[plant]\nK = 1.0\nT = 1.0\n', r"\[plant\] needs K, T and n.*missing n"),
    ('[plant]\nK = 1.0\nT = 1.0\nn = 3.0\ndata = "x.csv"\n', r"data replaces K, T, n"),
    ('[plant]\ndata = "missing.csv"\n', r"\[plant\] data = 'missing.csv': cannot read"),
    ('[plant]\nK = 1.0\nT = 1.0\nn = 1.5\n[search]\nchi = [0.5, 1.5]\n',
     r"\[search\] chi must be in \(0, 1.5\)"),
    ('[plant]\nK = 1.0\nT = 1.0\nn = 4.0\n[search]\nchi = [0.5, 2.0]\n',
     r"\[search\] chi must be in \(0, 2\)"),
    ('[plant]\nK = 1.0\nT = 1.0\nn = 4.0\n[search]\nchi = [0.5, 0.5]\n', "distinct"),
    ('[plant]\nK = 1.0\nT = 1.0\nn = 4.0\n[search]\nchi = 0.5\n', r"chi must be a non-empty"),
    ('[plant]\nK = 1.0\nT = 1.0\nn = 4.0\n[search]\nengine = "cmaes"\n',
     r"\[search\] engine must be one of 'gamultiobj', 'nsga2'"),
    ('[plant]\nK = 1.0\nT = 1.0\nn = 4.0\n[search]\npop = 2\n',
     r"\[search\] pop must be an integer in \[4, 100000\], got 2"),
    ('[plant]\nK = 1.0\nT = 1.0\nn = 4.0\n[search]\npop = 30.0\n',
     r"\[search\] pop must be an integer in \[4, 100000\], got a number"),
    ('[plant]\nK = 1.0\nT = 1.0\nn = 4.0\n[search]\ngens = -1\n',
     r"\[search\] gens must be an integer in \[0, 100000\]"),
    ('[plant]\nK = 1.0\nT = 1.0\nn = 4.0\n[search]\nseeds = 0\n',
     r"\[search\] seeds must be an integer in \[1, 100000\]"),
    ('[plant]\nK = 1.0\nT = 1.0\nn = 4.0\n[search]\nobjective = "nope"\n',
     r"\[search\] objective must be one of .*'evaluate'"),
    ('[plant]\nK = 1.0\nT = 1.0\nn = 4.0\n[search]\nmethod = "fast"\n',
     r"\[search\] method must be one of 'exact', 'approx'"),
    ('[plant]\nK = 1.0\nT = 1.0\nn = 4.0\n[search]\nlam = [0.5, 2.5]\n',
     r"\[search\] lam\[1\] must be in \(0, 2\)"),
    ('[plant]\nK = 1.0\nT = 1.0\nn = 4.0\n[search]\nkp = [3.0, 1.0]\n', r"kp must have lower"),
    ('[plant]\nK = 1.0\nT = 1.0\nn = 4.0\n[scenario]\nt_d = 1.0\n',
     r"\[scenario\] t_d must be >= t_r"),
    ('[plant]\nK = 1.0\nT = 1.0\nn = 4.0\n[scenario]\nt_end = "long"\n',
     r"\[scenario\] t_end must be a number"),
    ('[plant]\nK = 1.0\nT = 1.0\nn = 4.0\n[scenario]\nwhen = 1\n', r"unknown key 'when'"),
    ('[plant]\nK = 1.0\nT = 1.0\nn = 4.0\n[choose]\nrule = "utopia"\n',
     r"\[choose\] rule must be one of 'knee'"),
    ('[plant]\nK = 1.0\nT = 1.0\nn = 4.0\n[choose]\nenergy_budget = -5.0\n',
     r"\[choose\] energy_budget must be in \(0, inf\]"),
    ('[plant]\nK = 1.0\nT = 1.0\nn = 4.0\n[choose]\nrule = "knee"\nenergy_budget = 5.0\n',
     "not both"),
    ('[plant]\nK = 1.0\nT = 1.0\nn = 4.0\n[choose]\nmax_final_error = 0\n',
     r"\[choose\] max_final_error must be in \(0, inf\]"),
    ('[search]\npop = 30\n', r"\[plant\] is required"),
    ('[plant\nK = 1\n', "not valid TOML"),
]


@pytest.mark.parametrize("text,pattern", BAD)
def test_bad_config_exits_2_naming_the_key(tmp_path, capsys, text, pattern):
    cfg = _write(tmp_path, text)
    status = main(["tune", str(cfg), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert status == 2
    assert err.count("\n") == 1 and err.startswith("python -m fosp_utils tune: error:")
    assert __import__("re").search(pattern, err), err
    assert not (tmp_path / "out").exists()   # refused before anything ran


def test_config_defaults_are_the_papers():
    cfg = parse_config({"plant": {"K": 1, "T": 20, "n": 4}})
    assert cfg.scenario == Scenario()
    assert (cfg.settings.pop_size, cfg.settings.generations, cfg.seeds) == (30, 20, 1)
    assert cfg.objective == "evaluate" and cfg.rule == "knee"


@pytest.mark.parametrize("name", sorted({n for e in OBJECTIVES.values()
                                         for n in (e.name, *e.aliases)}))
def test_every_registered_objective_is_accepted(name):
    cfg = parse_config({"plant": {"K": 1, "T": 20, "n": 4}, "search": {"objective": name}})
    assert cfg.objective in OBJECTIVES


def test_missing_results_folder_unwritable(tmp_path, capsys):
    cfg = _write(tmp_path, SMALL)
    (tmp_path / "file").write_text("x")
    assert main(["tune", str(cfg), "--out", str(tmp_path / "file")]) == 2
    assert "--out" in capsys.readouterr().err


# ---------------------------------------------------------------------------
# a small tune, end to end


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    d = tmp_path_factory.mktemp("tune")
    cfg = load_config(_write(d, SMALL))
    res = tune(cfg, d / "out", workers=1)
    return cfg, res, d / "out"


def _archive_rows(out: Path, tag: str):
    """Every archive row of every result file, from the raw JSON."""
    rows = []
    for f in sorted((out / tag).glob("chi*_seed*.json")):
        doc = json.loads(f.read_text())
        a = doc["archive"]
        for k in range(len(a["kp"])):
            vals = [float(a[c][k]) for c in ("kp", "ki", "lam", "itae", "energy")]
            rows.append((float(doc["config"]["chi"]), *vals))
    return rows


def test_report_chosen_is_evaluate_on_the_config(small):
    cfg, res, out = small
    rep = json.loads((out / "report.json").read_text())
    c = rep["chosen"]
    ev = evaluate(c["kp"], c["ki"], c["lam"], c["chi"], plant=Plant(2.0, 10.0, 3.5),
                  scenario=Scenario(5.0, 1.0, 300.0, 2.0, 600.0))
    assert ev.stable and c["stable"] is True
    assert c["itae"] == ev.itae and c["energy"] == ev.energy
    assert rep["plant"] == {"K": 2.0, "T": 10.0, "n": 3.5, "L": 0.0}
    assert set(c) >= {"kp", "ki", "lam", "chi", "itae", "energy", "stable"}


def test_report_chosen_is_the_knee_of_the_pooled_archive(small):
    cfg, res, out = small
    rep = json.loads((out / "report.json").read_text())
    rows = [r for r in _archive_rows(out, rep["results"]) if math.isfinite(r[4] + r[5])]
    k = _knee_brute([r[4] for r in rows], [r[5] for r in rows])
    c = rep["chosen"]
    assert (c["chi"], c["kp"], c["ki"], c["lam"]) == rows[k][:4]
    # the archive's values are the exact evaluate values for the paper's objective
    assert (c["itae"], c["energy"]) == rows[k][4:]
    assert rep["archive"]["n_designs"] == len(rows)


def test_outputs_written(small):
    _, _, out = small
    for name in ("fronts.png", "response.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    md = (out / "report.md").read_text()
    assert "Chosen" in md and "knee" in md
    assert not list(out.glob(".tmp-*"))


def test_resume_is_cached_and_identical(small):
    cfg, res, out = small
    before = (out / "report.json").read_bytes()
    again = tune(cfg, out, workers=1)
    assert again.sweep.count("cached") == len(again.sweep.outcomes) == 2
    assert (out / "report.json").read_bytes() == before


def test_energy_budget_rule(small, tmp_path, capsys):
    cfg, res, shared = small
    out = tmp_path / "copy"   # the same results, so that the knee report stays as it was
    shutil.copytree(shared, out)
    rows = [r for r in _archive_rows(out, res.report["results"]) if math.isfinite(r[4] + r[5])]
    energies = sorted(r[5] for r in rows)
    budget = energies[len(energies) // 2]
    text = SMALL + f"[choose]\nenergy_budget = {budget!r}\n"
    res2 = tune(load_config(_write(tmp_path, text)), out, workers=1)
    assert res2.sweep.count("cached") == 2
    ok = [r for r in rows if r[5] <= budget]
    best = min(ok, key=lambda r: r[4])
    c = res2.report["chosen"]
    assert (c["chi"], c["kp"], c["ki"], c["lam"]) == best[:4]
    assert c["energy"] <= budget
    # a budget below every design: status 2 naming the smallest energy
    low = _write(tmp_path, SMALL + "[choose]\nenergy_budget = 1.0\n", "low.toml")
    assert main(["tune", str(low), "--out", str(out), "--workers", "1", "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert "energy_budget = 1" in err and f"{energies[0]:.6g}" in err


def test_export_accepts_the_report(small, tmp_path, capsys):
    _, res, out = small
    ctrl = tmp_path / "controller.json"
    status = main(["export", "--report", str(out / "report.json"), "--dt", "1.0",
                   "--t-d", "300", "--d", "2", "--t-end", "600", "--out", str(ctrl)])
    assert status == 0, capsys.readouterr().err
    doc = json.loads(ctrl.read_text())
    c = res.report["chosen"]
    assert doc["design"]["chi"] == c["chi"] and doc["design"]["kp"] == c["kp"]
    assert doc["model"]["n"] == 3.5
    # the exact loop of the export file is the tune report's chosen design
    assert doc["deviation"]["exact"]["itae"] == pytest.approx(c["itae"], rel=1e-12)


def test_workers_do_not_change_the_files(small, tmp_path):
    cfg, res, out = small
    other = tmp_path / "pool"
    status = main(["tune", str(_write(tmp_path, SMALL)), "--out", str(other), "--workers", "2",
                   "--no-progress"])
    assert status == 0
    tag = res.report["results"]
    for f in sorted((out / tag).glob("chi*.json")):
        assert (other / tag / f.name).read_bytes() == f.read_bytes()
    a = json.loads((out / "report.json").read_text())
    b = json.loads((other / "report.json").read_text())
    a["config"] = b["config"] = ""
    assert a == b


def test_plant_from_step_test(tmp_path):
    shutil.copy(STEP_TEST, tmp_path / "step.csv")
    sub = tmp_path / "cfgdir"
    sub.mkdir()
    cfg = load_config(_write(sub, '[plant]\ndata = "../step.csv"\n[search]\nchi = [1.0]\n'))
    t, u, y = read_step_test(STEP_TEST)
    ref = identify(t, u, y, delay=False)
    assert (cfg.plant.K, cfg.plant.T, cfg.plant.n) == (ref.K, ref.T, ref.n)
    assert cfg.identification["data"] == "../step.csv"
    assert cfg.identification["delay"] is False and cfg.identification["L"] == 0.0
    assert cfg.identification["n_se"] == ref.n_se


def test_api_raises_configerror_as_valueerror():
    with pytest.raises(ConfigError) as e:
        parse_config({"plant": {"K": 1, "T": 1, "n": 3, "L": 1}})
    assert isinstance(e.value, ValueError)


def test_max_final_error_filters_by_the_exact_output(small, tmp_path):
    from fosp_utils import simulate

    cfg, res, shared = small
    out = tmp_path / "copy"
    shutil.copytree(shared, out)
    sc = Scenario(5.0, 1.0, 300.0, 2.0, 600.0)
    rows = [r for r in _archive_rows(out, res.report["results"]) if math.isfinite(r[4] + r[5])]
    err = [abs(simulate(*r[1:4], r[0], plant=Plant(2.0, 10.0, 3.5), scenario=sc).y[-1] - 1.0)
           for r in rows]
    tol = float(sorted(err)[len(err) // 2])
    res2 = tune(load_config(_write(tmp_path, SMALL + f"[choose]\nmax_final_error = {tol!r}\n")),
                out, workers=1)
    kept = [r for r, e in zip(rows, err, strict=True) if e <= tol]
    k = _knee_brute([r[4] for r in kept], [r[5] for r in kept])
    c = res2.report["chosen"]
    assert (c["chi"], c["kp"], c["ki"], c["lam"]) == kept[k][:4]
    assert c["final_error"] <= tol
    assert res2.report["choose"]["max_final_error"] == tol


def test_other_objective_budget_uses_evaluate(tmp_path):
    # The toy objective's columns are not ITAE and energy: the budget rule must
    # re-evaluate every archived design with the exact simulator.
    text = SMALL.replace('objective = "paper"', 'objective = "toy"')
    res = tune(load_config(_write(tmp_path, text + "[choose]\nenergy_budget = 1e9\n")),
               tmp_path / "out", workers=1)
    tag = res.report["results"]
    rows0 = []
    for f in sorted((tmp_path / "out" / tag).glob("chi*_seed*.json")):
        doc = json.loads(f.read_text())
        a = doc["archive"]
        rows0 += [(float(doc["config"]["chi"]), float(a["kp"][k]), float(a["ki"][k]),
                   float(a["lam"][k])) for k in range(len(a["kp"]))]
    sc = Scenario(5.0, 1.0, 300.0, 2.0, 600.0)
    scored = []
    for chi, kp, ki, lam in rows0:
        ev = evaluate(kp, ki, lam, chi, plant=Plant(2.0, 10.0, 3.5), scenario=sc)
        if ev.stable:
            scored.append((ev.itae, ev.energy, chi, kp, ki, lam))
    best = min(scored)
    c = res.report["chosen"]
    assert (c["chi"], c["kp"], c["ki"], c["lam"]) == best[2:]
    assert (c["itae"], c["energy"]) == best[:2]
    assert res.report["search"]["objective"] == "toy"
