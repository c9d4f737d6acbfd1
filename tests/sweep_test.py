"""Tests of fosp_utils.sweep: result files, determinism, resume, validation, CLI."""

from __future__ import annotations

import importlib.util
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from fosp_utils import experiment, moga, sweep
from fosp_utils.__main__ import main
from fosp_utils.moga import GASettings

SMALL = GASettings(pop_size=8, generations=3)


def toy_jobs(chis=(0.4, 1.2), seeds=2, **kw):
    return sweep.make_jobs(chis, seeds, settings=kw.pop("settings", SMALL), objective="toy", **kw)


def tree(root):
    """{relative path: bytes} of every result file under root."""
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*.json"))}


def test_file_round_trips_every_float_and_inf(tmp_path):
    job = sweep.Job(chi=1.6, objective="toy", settings=SMALL)
    sweep.run_job(job, tmp_path)
    doc = sweep.read_result(job.path(tmp_path))
    res = moga.run(experiment.objective_function(job), job.space, job.settings, job.seed)
    ev = doc["evaluations"]
    X = np.column_stack([ev["kp"], ev["ki"], ev["lam"]])
    F = np.column_stack([ev["itae"], ev["energy"]])
    assert np.array_equal(X, res.X_eval) and np.array_equal(F, res.F_eval)  # bit-exact
    assert np.isinf(F).any()  # chi = 1.6 makes part of the toy box "unstable"
    assert np.array_equal(ev["generation"], res.gen_eval)
    assert np.array_equal(doc["final_population"]["rank"], res.rank)
    assert np.array_equal(doc["front"]["itae"], res.front_F[:, 0])
    assert np.array_equal(doc["archive"]["energy"], res.archive_F[:, 1])
    raw = json.loads(job.path(tmp_path).read_text())
    assert "inf" in raw["evaluations"]["itae"]  # JSON has no inf: encoded as a string
    assert raw["config"]["chi"] == 1.6 and raw["seed"] == job.seed
    assert set(raw["packages"]) == {"python", "numpy", "scipy", "deap", "moocore"}


def test_seed_comes_from_job_identity_only():
    a = sweep.Job(chi=0.4, seed_index=3, objective="toy")
    b = sweep.Job(chi=0.4, seed_index=3, objective="toy", settings=GASettings(generations=5))
    assert a.seed == b.seed == sweep.job_seed("gamultiobj", 0.4, 3)
    seeds = {sweep.job_seed(e, c, k) for e in ("gamultiobj", "nsga2") for c in (0.2, 0.4)
             for k in range(3)}
    assert len(seeds) == 12


def test_byte_identical_across_workers_and_chi_subsets(tmp_path):
    jobs = toy_jobs()
    sweep.run_sweep(jobs, tmp_path / "one", workers=1, progress=False)
    sweep.run_sweep(jobs, tmp_path / "two", workers=2, progress=False)
    alone = [j for j in jobs if j.chi == 1.2]
    sweep.run_sweep(alone, tmp_path / "alone", workers=1, progress=False)
    one, two, solo = tree(tmp_path / "one"), tree(tmp_path / "two"), tree(tmp_path / "alone")
    assert len(one) == 4 and one == two
    assert solo and all(one[k] == v for k, v in solo.items())


@pytest.mark.slow
def test_resume_after_a_killed_run_reuses_finished_jobs(tmp_path):
    jobs = toy_jobs()
    # The "killed" run: two of four jobs finished, plus the temp file of a
    # write in progress.
    first = sweep.run_sweep(jobs[:2], tmp_path, progress=False)
    assert first.count("computed") == 2
    (jobs[2].path(tmp_path).parent / f".tmp-{jobs[2].filename}.1-dead").write_text("{")
    before = {j.path(tmp_path): (j.path(tmp_path).read_bytes(), j.path(tmp_path).stat().st_mtime_ns)
              for j in jobs[:2]}
    report = sweep.run_sweep(jobs, tmp_path, workers=2, progress=False)
    assert [o.status for o in report.outcomes] == ["cached", "cached", "computed", "computed"]
    assert report.n_evaluations == 2 * SMALL.n_evaluations
    for p, (data, mtime) in before.items():
        assert p.read_bytes() == data and p.stat().st_mtime_ns == mtime
    assert not list(tmp_path.rglob(".tmp-*"))
    again = sweep.run_sweep(jobs, tmp_path, progress=False)
    assert again.count("cached") == 4 and again.n_evaluations == 0
    assert "evaluations in" in (tmp_path / "sweep.log").read_text()  # timings go to the log


def _rewrite(path, edit):
    doc = json.loads(path.read_text())
    edit(doc)
    doc.pop("payload_sha256")
    doc["payload_sha256"] = __import__("hashlib").sha256(
        experiment.canonical(doc).encode()).hexdigest()
    path.write_text(json.dumps(doc))


def test_corrupt_foreign_and_stale_files_are_reported_not_trusted(tmp_path):
    jobs = toy_jobs(chis=(0.4,), seeds=4)
    sweep.run_sweep(jobs, tmp_path, progress=False)
    good = tree(tmp_path)
    p = [j.path(tmp_path) for j in jobs]
    p[0].write_bytes(p[0].read_bytes()[:500])  # truncated
    p[1].write_text(p[1].read_text().replace('"seed_index": 1', '"seed_index": 1 ', 1)
                    .replace("0.4", "0.41", 1))  # edited by hand: checksum fails
    _rewrite(p[2], lambda d: d["code"].update(source_sha256="0" * 64))  # older code
    _rewrite(p[3], lambda d: d["config"]["settings"].update(pop_size=9))  # another config
    with pytest.warns(RuntimeWarning, match="recomputing") as rec:
        report = sweep.run_sweep(jobs, tmp_path, progress=False)
    assert len(rec) == 4
    assert [o.status for o in report.outcomes] == ["rejected", "rejected", "stale", "rejected"]
    assert tree(tmp_path) == good  # recomputed into place, byte for byte
    assert sorted(q.name for q in p[0].parent.glob("*.rejected")) == sorted(
        [p[0].name + ".rejected", p[1].name + ".rejected", p[3].name + ".rejected"])
    with pytest.raises(sweep.ResultError, match="payload_sha256"):
        sweep.read_result(p[1].with_name(p[1].name + ".rejected"))


def test_load_sweep_refuses_a_bad_file(tmp_path):
    from fosp_utils.results import load_sweep

    jobs = toy_jobs(chis=(0.4, 0.8), seeds=1)
    sweep.run_sweep(jobs, tmp_path, progress=False)
    docs = load_sweep(jobs[0].path(tmp_path).parent).docs
    assert [d["config"]["chi"] for d in docs] == [0.4, 0.8]
    jobs[1].path(tmp_path).write_text("[]")
    with pytest.raises(sweep.ResultError, match="not a fosp_utils.sweep/result"):
        load_sweep(jobs[0].path(tmp_path).parent)


def test_settings_select_the_directory(tmp_path):
    a = sweep.Job(chi=0.4, objective="toy", settings=SMALL)
    b = sweep.Job(chi=0.4, objective="toy", settings=GASettings(pop_size=8, generations=4))
    c = sweep.Job(chi=0.4, objective="toy", settings=SMALL, method="approx")
    assert len({a.tag, b.tag, c.tag}) == 3
    assert a.path(tmp_path).name == "chi0.4_seed000.json"


@pytest.mark.parametrize("chi", [0.0, -0.2, 4.5, math.nan, "x"])
def test_chi_out_of_range_names_chi(chi):
    with pytest.raises(ValueError, match="chi"):
        sweep.Job(chi=chi, objective="toy")


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [({"method": "rk4"}, "method"), ({"objective": "nope"}, "objective"),
     ({"seed_index": -1}, "seed_index")],
)
def test_bad_job_names_the_parameter(kwargs, name):
    with pytest.raises(ValueError, match=name):
        sweep.Job(chi=1.0, **kwargs)


def test_make_jobs_and_run_sweep_validation(tmp_path):
    with pytest.raises(ValueError, match="seeds"):
        sweep.make_jobs((0.2,), 0)
    with pytest.raises(ValueError, match="distinct"):
        sweep.make_jobs((0.2, 0.2), 1)
    with pytest.raises(ValueError, match="workers"):
        sweep.run_sweep(toy_jobs(), tmp_path, workers=0)


def test_cli_runs_and_rejects_bad_configuration(tmp_path, capsys):
    args = ["sweep", "--objective", "toy", "--chi", "0.5", "1.5", "--pop", "8", "--gens", "2",
            "--out", str(tmp_path), "--workers", "1", "--no-progress"]
    assert main(args) == 0
    assert len(list(tmp_path.rglob("chi*_seed000.json"))) == 2
    assert "2 computed" in capsys.readouterr().err
    for bad, name in ((["--pop", "3"], "pop_size"), (["--chi", "9"], "chi")):
        with pytest.raises(SystemExit) as exc:
            main(args + bad)
        assert exc.value.code == 2
        assert name in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main(args + ["--engine", "spea2"])
    assert exc.value.code == 2


@pytest.mark.skipif(importlib.util.find_spec("fosp_utils.simulate") is None,
                    reason="fosp_utils.simulate not available")
def test_real_evaluate_smoke(tmp_path):
    from fosp_utils.simulate import evaluate

    job = sweep.Job(chi=0.8, settings=GASettings(pop_size=4, generations=1))
    sweep.run_sweep([job], tmp_path, progress=False)
    ev = sweep.read_result(job.path(tmp_path))["evaluations"]
    assert len(ev["itae"]) == 8
    stable = np.isfinite(ev["itae"])
    assert stable.any() and (ev["itae"][stable] > 0).all() and (ev["energy"][stable] > 0).all()
    k = int(np.flatnonzero(stable)[0])
    direct = evaluate(ev["kp"][k], ev["ki"][k], ev["lam"][k], 0.8)
    assert (direct.itae, direct.energy) == (ev["itae"][k], ev["energy"][k])


# ---------------------------------------------------------------------------
# The command line: arguments checked up front, plant and scenario options


BASE = ["sweep", "--objective", "toy", "--chi", "0.5", "--pop", "8", "--gens", "2",
        "--workers", "1", "--no-progress"]


def _exit_status(args, capsys):
    with pytest.raises(SystemExit) as exc:
        main(args)
    return exc.value.code, capsys.readouterr().err


def test_bad_out_exits_2_with_a_message(tmp_path, capsys):
    a_file = tmp_path / "file"
    a_file.write_text("x")
    dangling = tmp_path / "dangling"
    dangling.symlink_to(tmp_path / "nowhere")
    for out, what in (("", "empty"), (str(a_file), "not a folder"),
                      (str(a_file / "under"), "not a folder"), (str(dangling), "dangling")):
        status, err = _exit_status(BASE + ["--out", out], capsys)
        assert status == 2 and what in err and "Traceback" not in err
        assert len(err.strip().splitlines()) == 1
    assert a_file.read_text() == "x" and not list(tmp_path.rglob("*.json"))


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into any folder")
def test_unwritable_out_exits_2(tmp_path, capsys):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        status, err = _exit_status(BASE + ["--out", str(locked / "r")], capsys)
    finally:
        locked.chmod(0o700)
    assert status == 2 and "not writable" in err


@pytest.mark.parametrize(("flag", "value", "name"), [
    ("--seeds", "100001", "--seeds"), ("--seeds", "0", "--seeds"),
    ("--first-seed", "-1", "--first-seed"), ("--retries", "101", "--retries"),
    ("--workers", "0", "--workers"), ("--workers", "5000", "--workers"),
    ("--pop", "1000000", "--pop"), ("--plant", "1,20", "--plant"),
    ("--plant", "1,x,4", "--plant"), ("--t-end", "-5", "t_end"),
])
def test_counts_and_options_are_bounded(tmp_path, capsys, flag, value, name):
    status, err = _exit_status(BASE + ["--out", str(tmp_path), flag, value], capsys)
    assert status == 2 and name in err
    assert not list(tmp_path.rglob("*.json"))


@pytest.mark.slow
def test_a_billion_seeds_is_refused_at_once_without_building_jobs(tmp_path):
    # Under a 1 GiB address-space limit the old CLI, which built every job
    # first, ran out of memory; now the bound is checked before any job exists.
    code = ("import resource, sys; resource.setrlimit(resource.RLIMIT_AS, (2**30, 2**30)); "
            "from fosp_utils.__main__ import main; sys.exit(main(sys.argv[1:]))")
    proc = subprocess.run([sys.executable, "-c", code, *BASE, "--seeds", "1000000000",
                           "--out", str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "--seeds must be in [1, 100000]" in proc.stderr
    grid = experiment.job_grid(sweep.PAPER_CHIS, experiment.MAX_SEEDS)
    assert len(grid) == 9 * experiment.MAX_SEEDS  # known without building a job
    first = next(iter(grid))
    assert (first.chi, first.seed_index) == (0.2, 0)


def test_run_sweep_consumes_jobs_lazily(tmp_path):
    jobs = toy_jobs(seeds=3)
    seen = []

    def gen():
        for k, job in enumerate(jobs):
            if k >= 2:  # in-process: the job before the previous one is written by now
                assert jobs[k - 2].path(tmp_path).exists()
            seen.append(job)
            yield job

    report = sweep.run_sweep(gen(), tmp_path, progress=False)
    assert report.count("computed") == len(jobs) == len(seen)


@pytest.mark.slow
def test_default_cli_config_keeps_the_folder_hash_and_plant_options_change_it(tmp_path, capsys):
    # The tag of the paper's sweep as computed by the code before the split
    # (and so the name of the folder the stored results are in).
    assert sweep.make_jobs([0.2])[0].tag == "gamultiobj-exact-evaluate-12f0a3635b"
    explicit = experiment.Job(chi=0.2, objective="paper", plant=sweep.Job(chi=1).plant,
                              model=sweep.Job(chi=1).plant)
    assert explicit.tag == "gamultiobj-exact-evaluate-12f0a3635b"
    args = BASE + ["--out", str(tmp_path)]
    assert main(args) == 0
    assert main(args + ["--plant", "1,20,4", "--t-r", "5", "--t-end", "1000"]) == 0
    assert "1 cached" in capsys.readouterr().err
    assert main(args + ["--plant", "2,10,3", "--model", "2,10,2.5", "--d", "2", "--t-end",
                        "600"]) == 0
    files = sorted(tmp_path.rglob("chi*.json"))
    assert len(files) == 2
    cfgs = [json.loads(p.read_text())["config"] for p in files]
    other = next(c for c in cfgs if c["plant"]["K"] == 2.0)
    assert other["plant"] == {"K": 2.0, "T": 10.0, "n": 3.0}
    assert other["model"] == {"K": 2.0, "T": 10.0, "n": 2.5}
    assert other["scenario"]["d"] == 2.0 and other["scenario"]["t_end"] == 600.0
    assert "model" not in next(c for c in cfgs if c is not other)


def test_help_lists_every_registered_objective(capsys):
    with pytest.raises(SystemExit):
        main(["sweep", "--help"])
    out = capsys.readouterr().out
    for entry in experiment.OBJECTIVES.values():
        assert entry.name in out and entry.summary[:30] in out.replace("\n", " ")
    assert "at most 100000" in out


def test_an_objective_is_one_registry_entry(tmp_path):
    entry = experiment.Objective("toy-copy", "fosp_utils.toy_problems:toy", "the toy again")
    experiment.register_objective(entry)
    try:
        with pytest.raises(ValueError, match="already registered"):
            experiment.register_objective(entry)
        job = sweep.Job(chi=1.2, objective="toy-copy", settings=SMALL)
        sweep.run_sweep([job], tmp_path, progress=False)
        doc = sweep.read_result(job.path(tmp_path))
        ref = sweep.compute_job(sweep.Job(chi=1.2, objective="toy", settings=SMALL)).document
        assert doc["config"]["objective"] == "toy-copy"
        assert doc["evaluations"]["itae"].tolist() == [
            math.inf if v == "inf" else v for v in ref["evaluations"]["itae"]]
    finally:
        del experiment.OBJECTIVES["toy-copy"]
    assert sweep.Job(chi=1.0, objective="paper").objective == "evaluate"


def test_approx_settings_enter_the_job_config_and_hash_only_when_given(tmp_path, capsys):
    from fosp_utils.__main__ import parse_approx
    from fosp_utils.approx import ApproxSettings

    # No --approx: the approx sweep's config and folder are those it had before the option.
    plain = experiment.Job(chi=0.6, method="approx")
    assert "approx" not in plain.config()
    fomcon = ApproxSettings("oustaloup", 1e-3, 1e3, 5)
    job = experiment.Job(chi=0.6, method="approx", approx=fomcon)
    assert job.config()["approx"] == {"method": "oustaloup", "wb": 1e-3, "wh": 1e3, "order": 5}
    fit = experiment.Job(chi=0.6, method="approx", approx=ApproxSettings())
    assert len({plain.tag, job.tag, fit.tag}) == 3
    assert parse_approx("oustaloup:1e-3:1e3:5") == fomcon
    assert parse_approx("fit") == ApproxSettings()
    assert parse_approx(None) is None
    for bad in ("oustaloup:1e-3", "oustaloup:a:b", "pade", "oustaloup:1e3:1e-3:5", ":1:2"):
        with pytest.raises(ValueError, match="approx"):
            parse_approx(bad)
    with pytest.raises(ValueError, match="method='approx'"):
        experiment.Job(chi=0.6, approx=fomcon)
    with pytest.raises(ValueError, match="ApproxSettings"):
        experiment.Job(chi=0.6, method="approx", approx="oustaloup")
    args = ["sweep", "--chi", "0.6", "--pop", "4", "--gens", "0", "--out", str(tmp_path),
            "--workers", "1", "--no-progress"]
    for bad in (["--approx", "oustaloup:1e-3:1e3:5"], ["--method", "approx", "--approx", "x"]):
        with pytest.raises(SystemExit) as exc:
            main(args + bad)
        assert exc.value.code == 2
        err = capsys.readouterr().err
        assert "--approx" in err and len(err.strip().splitlines()) == 1


def test_the_shared_pool_is_chosen_only_where_it_saves_time():
    # ceil(J / W) W > (1 + overhead) J: an odd small sweep on 2 workers, not 189 jobs.
    kinds = {j: type(sweep.local_executor(j, 2)).__name__ for j in (1, 2, 4, 9, 189, None)}
    assert kinds == {1: "SharedPoolExecutor", 2: "ProcessPoolJobExecutor",
                     4: "ProcessPoolJobExecutor", 9: "SharedPoolExecutor",
                     189: "ProcessPoolJobExecutor", None: "ProcessPoolJobExecutor"}
