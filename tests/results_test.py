"""Tests of fosp_utils.results: locating, loading, checking and computing stored sweeps."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import fosp_utils
from fosp_utils import experiment, results, store, sweep
from fosp_utils.moga import GASettings

SMALL = GASettings(pop_size=8, generations=2)
TOY = results.SweepSpec("toy", chis=(0.4, 1.2), seeds=2, make_target="make toy",
                        job_options={"objective": "toy", "settings": SMALL})


def test_root_is_found_from_the_package_not_the_working_directory(monkeypatch, tmp_path):
    monkeypatch.delenv(results.RESULTS_ENV, raising=False)
    monkeypatch.chdir(tmp_path)
    expected = Path(fosp_utils.__file__).resolve().parent.parent / "results"
    assert results.results_root() == expected
    monkeypatch.setenv(results.RESULTS_ENV, str(tmp_path / "elsewhere"))
    assert results.results_root() == (tmp_path / "elsewhere").resolve()


def test_paper_specs_are_the_make_targets_sweeps():
    jobs = results.PAPER_SWEEP.jobs()
    assert [j.chi for j in jobs] == list(sweep.PAPER_CHIS)
    assert {j.seed_index for j in jobs} == {0}
    seeds = results.SEEDS_SWEEP.jobs()
    assert len(seeds) == 9 * 21 and {j.seed_index for j in seeds} == set(range(21))
    # the CLI defaults (make sweep / make sweep-seeds) produce the same folder
    assert jobs[0].tag == seeds[0].tag == sweep.make_jobs([0.2])[0].tag


def test_missing_runs_raise_with_the_make_target(tmp_path):
    with pytest.raises(results.MissingResults, match="make toy") as err:
        results.load(TOY, tmp_path)
    assert "4 of the 4 runs" in str(err.value)


def test_compute_then_load_tidy_tables(tmp_path):
    sw = results.load(TOY, tmp_path, compute=True, workers=1)
    assert sw.chis == (0.4, 1.2) and sw.seeds == (0, 1) and len(sw.docs) == 4
    assert sw.directory == TOY.directory(tmp_path)
    ev = sw.table("evaluations")
    assert len(ev["chi"]) == 4 * SMALL.n_evaluations
    assert set(ev) >= {"chi", "seed_index", "generation", "kp", "ki", "lam", "itae", "energy"}
    assert all(len(v) == len(ev["chi"]) for v in ev.values())
    front = sw.table("front")
    one = sw.run(1.2, 1)["front"]
    rows = (front["chi"] == 1.2) & (front["seed_index"] == 1)
    assert np.array_equal(front["itae"][rows], one["itae"])
    hist = sw.table("history")
    assert len(hist["chi"]) == 4 * (SMALL.generations + 1)
    assert sw.versions()["code"] == sweep.code_version()
    with pytest.raises(KeyError):
        sw.run(0.8)
    with pytest.raises(ValueError, match="which"):
        sw.table("nope")


def test_second_load_reuses_files_and_ignores_extra_runs(tmp_path):
    results.load(TOY, tmp_path, compute=True, workers=1)
    before = {p: p.stat().st_mtime_ns for p in TOY.directory(tmp_path).glob("*.json")}
    fewer = results.SweepSpec("toy", chis=(0.4,), seeds=1, job_options=TOY.job_options)
    sw = results.load(fewer, tmp_path)  # compute=False: nothing may be missing
    assert [(d["config"]["chi"], d["config"]["seed_index"]) for d in sw.docs] == [(0.4, 0)]
    assert {p: p.stat().st_mtime_ns for p in before} == before


def test_stale_and_corrupt_runs_are_reported_then_recomputed(tmp_path):
    results.load(TOY, tmp_path, compute=True, workers=1)
    jobs = TOY.jobs()
    stale = jobs[0].path(tmp_path / "toy")
    doc = json.loads(stale.read_text())
    doc["code"]["source_sha256"] = "0" * 64  # "written by other code", checksum redone
    doc.pop("payload_sha256")
    doc = store.encode(doc)
    doc["payload_sha256"] = __import__("hashlib").sha256(
        experiment.canonical(doc).encode()).hexdigest()
    stale.write_text(json.dumps(doc))
    jobs[1].path(tmp_path / "toy").write_text("{ not json")
    problems = results.check_sweep(jobs, tmp_path / "toy", current=True)
    assert len(problems) == 2
    assert "other code" in problems[0] and "not readable" in problems[1]
    # by default only the corrupt file is unusable; the stale one is still read
    assert len(results.check_sweep(jobs, tmp_path / "toy")) == 1
    with pytest.raises(results.MissingResults, match="1 of the 4"):
        results.load(TOY, tmp_path)
    with pytest.raises(results.MissingResults, match="2 of the 4"):
        results.load(TOY, tmp_path, current=True)
    sw = results.load(TOY, tmp_path, compute=True, workers=1, current=True)
    assert len(sw.docs) == 4 and results.check_sweep(jobs, tmp_path / "toy", current=True) == []


def test_a_file_of_another_configuration_is_unusable(tmp_path):
    results.load(TOY, tmp_path, compute=True, workers=1)
    job = TOY.jobs()[0]
    other = sweep.Job(chi=job.chi, seed_index=job.seed_index, objective="toy",
                      settings=GASettings(pop_size=8, generations=1))
    sweep.run_job(other, tmp_path / "toy")
    # same file name only if the tag matched; write it over the job's file
    job.path(tmp_path / "toy").write_bytes(other.path(tmp_path / "toy").read_bytes())
    assert "configuration differs" in results.check_sweep([job], tmp_path / "toy")[0]


def test_load_sweep_needs_files(tmp_path):
    with pytest.raises(results.MissingResults, match="no result files"):
        results.load_sweep(tmp_path)
    with pytest.raises(ValueError, match="spec"):
        results.load("paper", tmp_path)  # type: ignore[arg-type]


def test_final_error_and_recovery_box():
    # the simulator's own doctest design recovers, and so does a faster one;
    # lam = 0.05 has almost no integral action and stays far from the set point
    table = {"kp": np.array([0.5, 1.0, 0.5]), "ki": np.array([0.02, 0.05, 0.02]),
             "lam": np.array([1.0, 1.0, 0.05]), "chi": np.array([0.8, 0.8, 0.8])}
    err = results.final_error(table)
    assert err[0] < 0.05 and err[1] < 0.05 and err[2] > 0.5
    table |= {"itae": np.array([4.0, 2.0, 9.0]), "energy": np.array([6.0, 8.0, 1.0])}
    box = results.recovery_box(table, err, quantile=1.0)
    assert box.ideal == (2.0, 1.0) and box.corner == (4.0, 8.0)
    with pytest.raises(ValueError, match="recovers"):
        results.recovery_box(table, np.ones(3))


def test_mutation_sweep_is_the_other_reading_on_its_own_folder():
    from fosp_utils.results import MUTATION_SWEEP, SEEDS_SWEEP

    jobs = MUTATION_SWEEP.jobs()
    assert len(jobs) == 3 * 21
    assert {j.settings.mutation for j in jobs} == {"uniform"}
    assert {j.settings.mutation_rate for j in jobs} == {0.05}
    assert MUTATION_SWEEP.directory().name != SEEDS_SWEEP.directory().name
