"""Tests of fosp_utils.store: every bad stored file is moved aside and recomputed, locks, modes.

Each corrupt kind is written into a job's place, then a sweep must report it
as rejected, keep it under a ``.rejected`` name, recompute the job
byte-identical to a clean run, and the book's loader must raise its own
MissingResults (never another exception, never hang).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import stat
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from fosp_utils import experiment, results, store, sweep
from fosp_utils.moga import GASettings

SMALL = GASettings(pop_size=8, generations=2)
TOY = results.SweepSpec("toy", chis=(0.4, 1.2), seeds=1, make_target="make toy",
                        job_options={"objective": "toy", "settings": SMALL})
TIMEOUT = 120
ROOT = Path(__file__).resolve().parent.parent


def tree(root):
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*.json"))}


def _resign(doc):
    doc.pop("payload_sha256", None)
    # json's default canonical text allows NaN: the checksum of a hostile file
    # is made to match, so only the strict reader can catch it.
    text = json.dumps(doc, sort_keys=True, separators=(",", ":"))
    doc["payload_sha256"] = hashlib.sha256(text.encode()).hexdigest()
    return doc


def _edit(path, fn):
    doc = json.loads(path.read_text())
    fn(doc)
    path.write_text(json.dumps(_resign(doc)))


def _nan(p):
    _edit(p, lambda d: d["evaluations"]["itae"].__setitem__(0, float("nan")))


def _infinity(p):
    _edit(p, lambda d: d["config"].__setitem__("chi", float("inf")))


def _deep(p):
    p.write_text('{"schema": "fosp_utils.sweep/result", "x": ' + "[" * 100000 + "]" * 100000 + "}")


def _no_config(p):
    _edit(p, lambda d: d.pop("config"))


def _wrong_type(p):
    _edit(p, lambda d: d.__setitem__("front", [1, 2, 3]))


def _string_code(p):
    _edit(p, lambda d: d.__setitem__("code", "abc"))


def _ragged(p):
    _edit(p, lambda d: d["front"]["itae"].append(1.0))


def _directory(p):
    p.unlink()
    p.mkdir()
    (p / "inside").write_text("x")


def _fifo(p):
    p.unlink()
    os.mkfifo(p)


def _symlink_to_fifo(p):
    p.unlink()
    os.mkfifo(p.with_name("pipe"))
    os.symlink(p.with_name("pipe"), p)


def _dangling(p):
    p.unlink()
    os.symlink(p.with_name("nowhere"), p)


def _binary(p):
    p.write_bytes(b"\xff\xfe\x00garbage")


CORRUPT = {"nan": _nan, "infinity": _infinity, "deep": _deep, "no-config": _no_config,
           "wrong-type": _wrong_type, "string-code": _string_code, "ragged": _ragged,
           "directory": _directory, "fifo": _fifo, "symlink-to-fifo": _symlink_to_fifo,
           "dangling-symlink": _dangling, "binary": _binary}

# Run in a child so that a reader that blocks on a FIFO fails the test
# instead of hanging it.
CHILD = textwrap.dedent("""
    import sys, warnings
    from fosp_utils import results, sweep
    from fosp_utils.moga import GASettings
    spec = results.SweepSpec("toy", chis=(0.4, 1.2), seeds=1, make_target="make toy",
                             job_options={"objective": "toy",
                                          "settings": GASettings(pop_size=8, generations=2)})
    root = sys.argv[1]
    try:
        results.load(spec, root)
    except results.MissingResults as e:
        assert "make toy" in str(e), e
        print("missing-ok")
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        rep = sweep.run_sweep(spec.jobs(), root + "/toy", progress=False)
    print(",".join(o.status for o in rep.outcomes), sum("recomputing" in str(x.message) for x in w))
    print(len(results.load(spec, root).docs))
""")


@pytest.mark.slow
@pytest.mark.parametrize("kind", sorted(CORRUPT))
def test_every_corrupt_kind_is_moved_aside_recomputed_and_reported(tmp_path, kind):
    clean = tmp_path / "clean"
    results.load(TOY, clean, compute=True, workers=1)
    root = tmp_path / "root"
    shutil.copytree(clean, root)
    victim = TOY.jobs()[0].path(root / "toy")
    CORRUPT[kind](victim)
    assert store.inspect(TOY.jobs()[0], victim).status == "rejected"
    proc = subprocess.run([sys.executable, "-c", CHILD, str(root)], capture_output=True,
                          text=True, timeout=TIMEOUT, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.split()
    assert lines == ["missing-ok", "rejected,cached", "1", "2"], proc.stdout
    moved = victim.with_name(victim.name + ".rejected")
    assert os.path.lexists(moved)  # kept under a name that says what it is
    assert tree(root / "toy") == tree(clean / "toy")  # recomputed, byte for byte


def test_stray_names_and_copies_are_ignored_by_every_loader(tmp_path):
    sw = results.load(TOY, tmp_path, compute=True, workers=1)
    folder = TOY.directory(tmp_path)
    first = TOY.jobs()[0].path(tmp_path / "toy")
    shutil.copy(first, folder / "chi0.4_seed000 (copy).json")
    (folder / "chi0.8_seed000.json~").write_text("{")
    (folder / "chi0.8_seedx.json").write_text("{")
    (folder / "chi0.80_seed000.json").write_text("{")
    (folder / "notes.txt").write_text("hello")
    os.mkfifo(folder / "chi1.0_seed001 (2).json")
    assert len(results.load_sweep(folder).docs) == 2
    assert len(results.load(TOY, tmp_path).docs) == len(sw.docs) == 2


def test_load_checks_completeness_and_configuration(tmp_path):
    results.load(TOY, tmp_path, compute=True, workers=1)
    extra = results.SweepSpec("toy", chis=(0.4, 1.2), seeds=3, job_options=TOY.job_options)
    results.load(extra, tmp_path, compute=True, workers=1)  # more runs in the same folder
    assert len(results.load(TOY, tmp_path).docs) == 2
    TOY.jobs()[1].path(tmp_path / "toy").unlink()
    with pytest.raises(results.MissingResults, match=r"(?s)1 of the 2 runs.*make toy"):
        results.load(TOY, tmp_path)


def test_result_folder_that_is_a_file_is_moved_aside(tmp_path):
    job = TOY.jobs()[0]
    out = tmp_path / "toy"
    out.mkdir()
    (out / job.tag).write_text("not a folder")
    with pytest.warns(RuntimeWarning, match="not a folder"):
        rep = sweep.run_sweep([job], out, progress=False)
    assert rep.count("computed") == 1 and (out / f"{job.tag}.rejected").read_text()
    assert store.inspect(job, job.path(out)).status == "cached"


def test_temp_debris_of_any_kind_does_not_stop_a_sweep(tmp_path):
    jobs = TOY.jobs()
    folder = jobs[0].path(tmp_path).parent
    folder.mkdir(parents=True)
    (folder / ".tmp-abc.json").mkdir()  # a directory where a temp file would be
    (folder / ".tmp-old.json").write_text("{")  # a killed run's file, old naming
    rep = sweep.run_sweep(jobs, tmp_path, progress=False)
    assert rep.count("computed") == 2
    assert (folder / ".tmp-abc.json").is_dir() and not (folder / ".tmp-old.json").exists()


def test_stale_file_is_kept_aside_not_overwritten(tmp_path):
    job = TOY.jobs()[0]
    sweep.run_sweep([job], tmp_path, progress=False)
    p = job.path(tmp_path)
    _edit(p, lambda d: d["code"].__setitem__("source_sha256", "0" * 64))
    old = p.read_bytes()
    with pytest.warns(RuntimeWarning, match="other code"):
        rep = sweep.run_sweep([job], tmp_path, progress=False)
    assert rep.outcomes[0].status == "stale"
    assert p.with_name(p.name + ".stale").read_bytes() == old
    assert store.inspect(job, p).status == "cached"


def test_written_files_are_strict_json_with_umask_modes(tmp_path):
    job = TOY.jobs()[1]  # chi = 1.2: part of the toy box is "unstable" (inf)
    old = os.umask(0o022)
    try:
        sweep.run_sweep([job], tmp_path / "a", progress=False)
        os.umask(0o007)
        sweep.run_sweep([job], tmp_path / "b", progress=False)
    finally:
        os.umask(old)
    assert stat.S_IMODE(job.path(tmp_path / "a").stat().st_mode) == 0o644
    assert stat.S_IMODE(job.path(tmp_path / "b").stat().st_mode) == 0o660

    def no_constants(name):
        raise AssertionError(f"non-standard literal {name}")

    json.loads(job.path(tmp_path / "a").read_text(), parse_constant=no_constants)
    with pytest.raises(ValueError):
        store.write_result(tmp_path / "x.json", {"a": float("nan")})
    assert not list(tmp_path.glob("*x.json*"))


@pytest.mark.slow
def test_a_claimed_job_is_waited_for_not_computed_twice(tmp_path):
    # Another process claims job 0 and writes its temp file, then, after this
    # process's sweep has started, writes the result and lets go.
    jobs = TOY.jobs()
    holder = textwrap.dedent(f"""
        import sys, time
        from fosp_utils import results, store, sweep
        from fosp_utils.moga import GASettings
        job = results.SweepSpec("toy", chis=(0.4, 1.2), seeds=1, job_options={{
            "objective": "toy", "settings": GASettings(pop_size=8, generations=2)}}).jobs()[0]
        path = job.path({str(tmp_path)!r})
        st = store.FolderStore(path.parent)
        assert st.claim(job.filename)
        tmp = path.with_name(f".tmp-{{path.name}}.holder")
        tmp.write_text("partial")
        print("held", flush=True)
        time.sleep(3)
        tmp.unlink()  # fails if the other sweep removed a live writer's temp file
        store.write_result(path, sweep.compute_job(job).document)
        st.close()
    """)
    proc = subprocess.Popen([sys.executable, "-c", holder], stdout=subprocess.PIPE, text=True,
                            cwd=ROOT)
    try:
        assert proc.stdout.readline().strip() == "held"
        rep = sweep.run_sweep(jobs, tmp_path, progress=False)
    finally:
        assert proc.wait(TIMEOUT) == 0
    assert [o.status for o in rep.outcomes] == ["cached", "computed"]
    assert rep.outcomes[0].message == "computed by another sweep"
    assert store.inspect(jobs[0], jobs[0].path(tmp_path)).status == "cached"


@pytest.mark.slow
def test_concurrent_cli_sweeps_compute_each_job_once(tmp_path):
    args = [sys.executable, "-m", "fosp_utils", "sweep", "--objective", "toy", "--chi", "1.0",
            "--seeds", "40", "--pop", "8", "--gens", "2", "--workers", "1", "--no-progress"]
    procs = []
    for _ in range(3):
        procs.append(subprocess.Popen(args + ["--out", str(tmp_path / "race")], cwd=ROOT,
                                      stderr=subprocess.PIPE, text=True))
        __import__("time").sleep(0.3)
    errs = [p.communicate(timeout=TIMEOUT)[1] for p in procs]
    assert [p.returncode for p in procs] == [0, 0, 0], errs
    computed = sum(int(e.split(" computed")[0].split()[-1]) for e in errs)
    assert computed == 40, errs
    solo = subprocess.run(args + ["--out", str(tmp_path / "solo")], cwd=ROOT,
                          capture_output=True, text=True, timeout=TIMEOUT)
    assert solo.returncode == 0
    assert tree(tmp_path / "race") == tree(tmp_path / "solo")
    assert not [p for p in (tmp_path / "race").rglob(".tmp-*")]


CODE_CHILD = "from fosp_utils import store; print(store.code_version()['source_sha256'])"


def _hash_of(pkg_parent):
    env = dict(os.environ, PYTHONPATH=str(pkg_parent))
    return subprocess.run([sys.executable, "-c", CODE_CHILD], env=env, capture_output=True,
                          text=True, timeout=TIMEOUT, check=True, cwd=pkg_parent).stdout.strip()


@pytest.mark.slow
def test_editing_executors_cli_or_store_leaves_results_current(tmp_path):
    shutil.copytree(ROOT / "fosp_utils", tmp_path / "fosp_utils",
                    ignore=shutil.ignore_patterns("__pycache__"))
    before = _hash_of(tmp_path)
    assert before == store.code_version()["source_sha256"]
    for name in ("executors.py", "__main__.py", "sweep.py", "store.py", "cluster.py",
                 "results.py"):
        with open(tmp_path / "fosp_utils" / name, "a") as fh:
            fh.write("\n# an edit that cannot change a number\n")
    assert _hash_of(tmp_path) == before
    # Comments, docstrings and layout of a module that computes numbers do not
    # count either: the hash is over its syntax tree without docstrings.
    sim = tmp_path / "fosp_utils" / "simulate.py"
    src = sim.read_text()
    edited = src.replace('"""', '"""Reworded. ', 1) + "\n\n# a comment-only edit\n"
    sim.write_text(edited)
    assert _hash_of(tmp_path) == before
    with open(sim, "a") as fh:
        fh.write("\n_AN_EDIT_THAT_RUNS = 1\n")
    assert _hash_of(tmp_path) != before


def test_code_fingerprint_ignores_comments_and_docstrings_only():
    a = 'def f(x):\n    """Doc."""\n    return x + 1  # why\n'
    b = 'def f(x):\n    """Other words."""\n\n    return (x +\n            1)\n'
    c = 'def f(x):\n    """Doc."""\n    return x + 2\n'
    assert store.code_fingerprint(a) == store.code_fingerprint(b)
    assert store.code_fingerprint(a) != store.code_fingerprint(c)
    # A function whose body is only a docstring still has a body.
    assert store.code_fingerprint('def g():\n    """Doc."""\n') == store.code_fingerprint(
        "def g():\n    pass\n")


NOT_RESULT_CODE = {"__init__.py", "__main__.py", "sweep.py", "store.py", "executors.py",
                   "cluster.py", "results.py", "plotting.py", "stats.py", "baselines.py",
                   "robustness.py", "export.py", "identify.py", "cli_export.py",
                   "cli_identify.py", "indices.py", "selection.py", "tables.py", "lti.py",
                   "floor.py", "pi_tuning.py", "smith.py", "explorer.py"}

LOADED = textwrap.dedent("""
    import sys
    from fosp_utils import executors, experiment
    from fosp_utils.moga import GASettings
    s = GASettings(pop_size=4, generations=1)
    for obj in sorted(experiment.OBJECTIVES):
        for method in experiment.METHODS:
            executors.compute_job(experiment.Job(chi=0.8, objective=obj, method=method, settings=s))
    print(" ".join(sorted(m.split(".")[1] + ".py" for m in sys.modules
                          if m.startswith("fosp_utils."))))
""")


@pytest.mark.slow
def test_every_module_a_job_runs_is_in_the_result_hash():
    # A module that a job imports but the hash leaves out could change a
    # number without making stored results stale; a new module must be
    # classified here or in store.RESULT_CODE.
    out = subprocess.run([sys.executable, "-c", LOADED], capture_output=True, text=True,
                         timeout=TIMEOUT, cwd=ROOT, check=True).stdout.split()
    unclassified = set(out) - set(store.RESULT_CODE) - NOT_RESULT_CODE
    assert not unclassified
    assert not set(store.RESULT_CODE) & NOT_RESULT_CODE
    assert {"experiment.py", "objectives.py", "moga.py", "simulate.py"} <= set(out)
    assert experiment.canonical({"b": 1, "a": [1.5]}) == '{"a":[1.5],"b":1}'


# SHA-256 (first 16 hex digits) of the files the code before the split into
# experiment/store/executors wrote for these jobs (computed with that code),
# with the two lines that must differ (the code hash and the checksum over
# it) left out. Only jobs whose numbers are plain Python arithmetic: an exact
# job's last bits depend on the CPU, because numpy and OpenBLAS choose their
# SIMD kernels (exp, log, FFT, dot products) per CPU at run time. The digest of
# the ("evaluate", 0.6, 0, 4, 1) job taken on the machine of 2026-12-15 does
# not match on the AMD EPYC of 2026-12-18 (no AVX-512), whichever OpenBLAS
# core type is forced, so that job is checked against the engine on the
# machine that runs the test instead (next test).
BEFORE_SPLIT = {
    ("toy", 0.4, 0, 8, 3): "e10d540e34f2dfd2",
    ("toy", 1.6, 1, 8, 3): "56d41a4eefc51931",
    ("zdt1", 1.2, 0, 8, 3): "c6edbf29ab9ef628",
}


@pytest.mark.parametrize("key", sorted(BEFORE_SPLIT))
def test_files_are_byte_identical_to_the_code_before_the_split(tmp_path, key):
    objective, chi, seed, pop, gens = key
    job = experiment.Job(chi=chi, seed_index=seed, objective=objective,
                         settings=GASettings(pop_size=pop, generations=gens))
    sweep.run_sweep([job], tmp_path, progress=False)
    lines = [ln for ln in job.path(tmp_path).read_text().splitlines()
             if "source_sha256" not in ln and "payload_sha256" not in ln]
    assert hashlib.sha256("\n".join(lines).encode()).hexdigest()[:16] == BEFORE_SPLIT[key]


def test_an_exact_job_file_holds_the_engines_numbers_bit_for_bit(tmp_path):
    from fosp_utils import evaluate

    job = experiment.Job(chi=0.6, seed_index=0, objective="evaluate",
                         settings=GASettings(pop_size=4, generations=1))
    sweep.run_sweep([job], tmp_path, progress=False)
    ev = store.read_result(job.path(tmp_path))["evaluations"]
    assert len(ev["kp"]) == 8
    for kp, ki, lam, itae, energy in zip(*(ev[k] for k in ("kp", "ki", "lam", "itae", "energy")),
                                         strict=True):
        e = evaluate(float(kp), float(ki), float(lam), 0.6)
        assert (e.itae, e.energy) == (itae, energy)


def test_a_seeded_fingerprint_is_used_only_while_its_file_is_unchanged(tmp_path):
    # What a sweep worker receives from its client (executors._worker_init).
    path = tmp_path / "mod.py"
    path.write_text("x = 1\n")
    st = path.stat()
    store.seed_fingerprints({(str(path), st.st_mtime_ns, st.st_size): "seeded"})
    assert store._fingerprint_of(path) == "seeded"
    assert store.known_fingerprints()[(str(path), st.st_mtime_ns, st.st_size)] == "seeded"
    path.write_text("x = 12\n")  # another size (and mtime): parsed afresh
    assert store._fingerprint_of(path) == store.code_fingerprint("x = 12\n")
