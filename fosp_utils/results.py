"""Stored sweep results for the book: where they live, loading them, computing the missing ones.

The chapters read two sweeps (see the Makefile targets ``sweep`` and
``sweep-seeds``):

``paper``
    The paper's experiment: the nine chi of Sec. 4, one seed, population 30,
    20 generations, the exact simulator (:data:`PAPER_SWEEP`).
``seeds21``
    The same with 21 seeds per chi (:data:`SEEDS_SWEEP`), for the statistics
    of chapter 5.

The class study (chapter "Across the class", ``make sweep-class``) adds one
sweep per plant order, :data:`CLASS_SWEEPS`, read by :func:`load_class`.

All are found under :func:`results_root`, located from this package's
install location (the repository's ``results/`` beside ``fosp_utils/``),
never from the working directory: Jupyter Book and nbval run a notebook with
its own folder as the working directory.

:func:`load_paper` computes the paper's run itself (about 15-30 s on two
cores) when a file is missing or unusable; :func:`load_seeds` never does (it
would take minutes) and raises :class:`MissingResults` naming the ``make``
target instead.

Which files are usable. The rule is :func:`fosp_utils.store.inspect`, the
one the sweep applies before reusing a file: a regular file, strict JSON of
the result schema, a matching checksum, and exactly the job's
configuration. Only the names a sweep writes are read; stray files (copies,
editor backups, folders) in a result folder are ignored. By default a file
written by other code or packages ("stale") is still used: the book then
shows it while ``make sweep`` would recompute it; ``current=True`` refuses
it too. The source hash covers only the modules that can change a number
(:data:`fosp_utils.store.RESULT_CODE`), so editing the sweep, the CLI or
this module does not make results stale. The reproducibility appendix
reports which code and packages wrote the files the book shows.

A loaded sweep is a :class:`Sweep`: the verified documents of
:func:`fosp_utils.store.read_result` plus tidy tables, i.e. one dict of
equal-length numpy columns per table kind, with ``chi`` and ``seed_index``
columns so that every row says which run it came from.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from fosp_utils.approx import ApproxSettings
from fosp_utils.experiment import PAPER_CHIS, Job, make_jobs
from fosp_utils.moga import GASettings
from fosp_utils.scenario import PAPER_SCENARIO, Scenario
from fosp_utils.stats import Box
from fosp_utils.store import (
    code_version,
    decode_tables,
    inspect,
    package_versions,
    read_result,
    result_paths,
)
from fosp_utils.sweep import run_sweep

__all__ = [
    "RESULTS_ENV",
    "SweepSpec",
    "PAPER_SWEEP",
    "SEEDS_SWEEP",
    "CONVERGE_SWEEPS",
    "DEVIATION_SWEEP",
    "APPROX_SWEEPS",
    "MissingResults",
    "Sweep",
    "results_root",
    "check_sweep",
    "load_sweep",
    "load",
    "load_paper",
    "load_seeds",
    "CLASS_SWEEPS",
    "load_class",
    "TABLES",
    "final_error",
    "recovery_box",
]

#: Environment variable that overrides :func:`results_root` (tests, other checkouts).
RESULTS_ENV = "FOSP_RESULTS"

#: Tables of a result document that :meth:`Sweep.table` can stack.
TABLES = ("front", "archive", "evaluations", "final_population", "history")


class MissingResults(FileNotFoundError):
    """A sweep's result files are missing, stale or invalid, and are not computed here."""


@dataclass(frozen=True)
class SweepSpec:
    """A named sweep: its sub-folder of the results root, chi values and seeds.

    Parameters
    ----------
    name : str
        Sub-folder of :func:`results_root` (``"paper"``, ``"seeds21"``).
    chis : tuple of float
        Predictor orders.
    seeds : int
        Seed indices ``0 .. seeds - 1`` per chi, >= 1.
    make_target : str
        The ``make`` target that (re)produces it, quoted in error messages.
    job_options : mapping
        Further :class:`fosp_utils.experiment.Job` fields (default: the paper's
        settings, bounds, plant, scenario and exact method).
    """

    name: str
    chis: tuple[float, ...] = PAPER_CHIS
    seeds: int = 1
    make_target: str = "make sweep"
    job_options: Mapping[str, object] = field(default_factory=dict)

    def jobs(self) -> list[Job]:
        """The sweep's jobs, chi-major."""
        return make_jobs(self.chis, self.seeds, **self.job_options)  # type: ignore[arg-type]

    def directory(self, root: str | os.PathLike[str] | None = None) -> Path:
        """``<root>/<name>/<tag>``: the folder holding the result files."""
        root = results_root() if root is None else Path(root)
        return root / self.name / self.jobs()[0].tag


#: The paper's experiment (``make sweep``).
PAPER_SWEEP = SweepSpec("paper", seeds=1, make_target="make sweep")
#: 21 seeds per chi (``make sweep-seeds``).
SEEDS_SWEEP = SweepSpec("seeds21", seeds=21, make_target="make sweep-seeds")
#: The other reading of the paper's "mutation probability 0.05": MATLAB's
#: uniform mutation at a per-gene rate of 0.05, 21 seeds at three chi
#: (``make sweep-mutation``), to compare with the same runs of SEEDS_SWEEP.
MUTATION_SWEEP = SweepSpec(
    "mutation-uniform", chis=(0.6, 1.0, 1.4), seeds=21, make_target="make sweep-mutation",
    job_options={"settings": GASettings(mutation="uniform", mutation_rate=0.05)},
)

# Chapter 5b's studies (issue 13 sec. 4-6), sized to run together in about
# 6 minutes on two cores; the Makefile targets hold the same settings.
_FEW = (0.6, 1.0, 1.4)
#: Convergence (``make sweep-converge``): 3 chi x 3 seeds at 100 generations
#: with each engine, and NSGA-II at the paper's 20 generations (gamultiobj's
#: 20-generation runs with these seed indices are in :data:`SEEDS_SWEEP`).
CONVERGE_SWEEPS: dict[str, SweepSpec] = {
    f"{engine}-{gens}": SweepSpec(
        "converge", chis=_FEW, seeds=3, make_target="make sweep-converge",
        job_options={"settings": GASettings(engine=engine, generations=gens)})
    for engine, gens in (("gamultiobj", 100), ("nsga2", 100), ("nsga2", 20))
}
#: The practitioner's objective, ITAE and the energy of u - u_ss
#: (``make sweep-deviation``): 5 chi x 7 seeds, 20 generations.
DEVIATION_SWEEP = SweepSpec("deviation", chis=(0.2, 0.6, 1.0, 1.4, 1.8), seeds=7,
                            make_target="make sweep-deviation",
                            job_options={"objective": "deviation"})
#: The paper's route, the GA on the approximated loop (``make sweep-approx``):
#: 3 chi x 5 seeds with Oustaloup N = 5 on [1e-3, 1e3] rad/s (FOMCON's
#: default), 3 chi x 3 seeds with the simulator's default fit (about 17 times
#: dearer per evaluation than the exact loop; Oustaloup's about 10 times).
APPROX_SWEEPS: dict[str, SweepSpec] = {
    "oustaloup": SweepSpec("approx", chis=_FEW, seeds=5, make_target="make sweep-approx",
                           job_options={"method": "approx",
                                        "approx": ApproxSettings("oustaloup", 1e-3, 1e3, 5)}),
    "fit": SweepSpec("approx", chis=_FEW, seeds=3, make_target="make sweep-approx",
                     job_options={"method": "approx"}),
}


def _class_sweeps() -> dict[float, SweepSpec]:
    from fosp_utils.classstudy import (
        CLASS_CHIS,
        CLASS_ORDERS,
        CLASS_SEEDS,
        class_folder,
        class_plant,
        class_scenario,
    )

    return {n: SweepSpec(class_folder(n), chis=CLASS_CHIS, seeds=CLASS_SEEDS,
                         make_target="make sweep-class",
                         job_options={"plant": class_plant(n), "scenario": class_scenario(n)})
            for n in CLASS_ORDERS}


#: The study across the class (``make sweep-class``): one sweep per plant order
#: of :mod:`fosp_utils.classstudy`, keyed by the order.
CLASS_SWEEPS: dict[float, SweepSpec] = _class_sweeps()


def results_root() -> Path:
    """The repository's ``results/`` folder, found from this package's location.

    ``$FOSP_RESULTS`` overrides it. The folder need not exist yet.
    """
    env = os.environ.get(RESULTS_ENV)
    if env:
        return Path(env).expanduser().resolve()
    return Path(__file__).resolve().parent.parent / "results"


@dataclass(frozen=True)
class Sweep:
    """The verified result documents of one sweep folder, sorted by (chi, seed).

    Attributes
    ----------
    directory : Path
    docs : tuple of dict
        As returned by :func:`fosp_utils.store.read_result`.
    """

    directory: Path
    docs: tuple[dict, ...]

    @property
    def chis(self) -> tuple[float, ...]:
        """Distinct chi values, increasing."""
        return tuple(sorted({float(d["config"]["chi"]) for d in self.docs}))

    @property
    def seeds(self) -> tuple[int, ...]:
        """Distinct seed indices, increasing."""
        return tuple(sorted({int(d["config"]["seed_index"]) for d in self.docs}))

    def run(self, chi: float, seed_index: int = 0) -> dict:
        """The document of one ``(chi, seed index)`` run.

        Raises
        ------
        KeyError
            If the sweep has no such run.
        """
        for d in self.docs:
            c = d["config"]
            if np.isclose(c["chi"], chi, rtol=0, atol=1e-12) and c["seed_index"] == seed_index:
                return d
        raise KeyError(f"no run with chi={chi!r}, seed_index={seed_index!r} in {self.directory}")

    def table(self, which: str = "front") -> dict[str, NDArray]:
        """One tidy table over all runs: the ``which`` table of every document, stacked.

        Parameters
        ----------
        which : {"front", "archive", "evaluations", "final_population", "history"}

        Returns
        -------
        dict of str to ndarray
            Columns ``chi`` and ``seed_index`` first, then the table's own
            columns (``kp, ki, lam, itae, energy`` and, by table,
            ``generation``, ``rank``, ``crowding`` or the history fields).
        """
        if which not in TABLES:
            raise ValueError(f"which must be one of {TABLES}, got {which!r}")
        if not self.docs:
            raise ValueError(f"{self.directory}: no runs to tabulate")
        names = list(self.docs[0][which])
        cols: dict[str, list[NDArray]] = {"chi": [], "seed_index": [], **{k: [] for k in names}}
        for d in self.docs:
            t = d[which]
            m = len(next(iter(t.values()))) if t else 0
            cols["chi"].append(np.full(m, float(d["config"]["chi"])))
            cols["seed_index"].append(np.full(m, int(d["config"]["seed_index"]), dtype=np.int64))
            for k in names:
                cols[k].append(np.asarray(t[k]))
        return {k: np.concatenate(v) for k, v in cols.items()}

    def versions(self) -> dict[str, dict[str, str]]:
        """``{"code": ..., "packages": ...}`` shared by all runs.

        Raises
        ------
        ValueError
            If the runs disagree (a sweep mixing code or package versions).
        """
        seen = {(tuple(sorted(d["code"].items())), tuple(sorted(d["packages"].items())))
                for d in self.docs}
        if len(seen) != 1:
            raise ValueError(f"{self.directory}: runs were written by {len(seen)} different "
                             "code or package versions")
        d = self.docs[0]
        return {"code": dict(d["code"]), "packages": dict(d["packages"])}


def load_sweep(directory: str | os.PathLike[str]) -> Sweep:
    """Read and verify every result file of one sweep folder (``<out>/<tag>``).

    Only the names a sweep writes (``chi<chi>_seed<NNN>.json``) are read;
    stray files are ignored. Only the file itself is verified
    (:func:`fosp_utils.store.read_result`): the folder may hold any runs,
    complete or not. The book's chapters use :func:`load` (or
    :func:`load_paper`, :func:`load_seeds`), which checks that exactly the
    runs of a sweep are there with its configuration.

    Raises
    ------
    MissingResults
        If the folder does not exist or holds no result file.
    fosp_utils.store.ResultError
        On the first unreadable or invalid file.
    """
    directory = Path(directory)
    paths = result_paths(directory)
    if not paths:
        raise MissingResults(f"no result files in {directory}")
    docs = [read_result(p) for p in paths]
    docs.sort(key=lambda d: (d["config"]["chi"], d["config"]["seed_index"]))
    return Sweep(directory, tuple(docs))


def _verdicts(jobs: Sequence[Job], out: str | os.PathLike[str], current: bool) -> list:
    code, packages = code_version(), package_versions()
    return [inspect(j, j.path(out), code, packages) for j in jobs]


def _problem(v: object, current: bool) -> str | None:
    if v.status == "cached" or (v.status == "stale" and not current):  # type: ignore[attr-defined]
        return None
    return v.reason  # type: ignore[attr-defined]


def check_sweep(jobs: Sequence[Job], out: str | os.PathLike[str], *,
                current: bool = False) -> list[str]:
    """Problems that keep stored results of ``jobs`` under ``out`` from being used.

    A job's file must pass :func:`fosp_utils.store.inspect` (the sweep's
    rule) as ``cached``, or as ``stale`` unless ``current=True``.

    Returns
    -------
    list of str
        One message per unusable job; empty when all are usable.
    """
    return [p for v in _verdicts(jobs, out, current) if (p := _problem(v, current))]


def load(spec: SweepSpec, root: str | os.PathLike[str] | None = None, *,
         compute: bool = False, workers: int | None = None, current: bool = False) -> Sweep:
    """Load the runs of ``spec`` under ``root``, computing unusable ones if ``compute``.

    Parameters
    ----------
    spec : SweepSpec
    root : path, optional
        Results root; default :func:`results_root`. Files live in
        ``<root>/<spec.name>/<tag>/``.
    compute : bool
        Run the missing or stale jobs through :func:`fosp_utils.sweep.run_sweep`
        (no progress bar; its warnings about replaced files are silenced);
        if False, raise instead.
    workers : int, optional
        Worker processes; default all cores. With one worker the jobs run in
        this process.
    current : bool
        Also require the current code and package versions (see the module
        notes); stale runs then count as unusable.

    Returns
    -------
    Sweep
        Exactly the runs of ``spec`` (other files in the folder are ignored).

    Raises
    ------
    MissingResults
        If runs are unusable and ``compute`` is False; the message lists them
        and names ``spec.make_target``.
    """
    if not isinstance(spec, SweepSpec):
        raise ValueError(f"spec must be a SweepSpec, got {type(spec).__name__}")
    root = results_root() if root is None else Path(root)
    out = root / spec.name
    jobs = spec.jobs()
    problems = check_sweep(jobs, out, current=current)
    if problems and not compute:
        raise MissingResults(_missing_message(spec, out, problems, len(jobs)))
    if problems:
        n = workers or os.cpu_count() or 1
        with warnings.catch_warnings():
            # run_sweep warns about each stale file it replaces; a notebook
            # must not print that on stderr (it fails the book build).
            warnings.simplefilter("ignore", RuntimeWarning)
            run_sweep(jobs, out, workers=n, progress=False, in_process=n == 1)
    verdicts = _verdicts(jobs, out, current)
    left = [p for v in verdicts if (p := _problem(v, current))]
    if left:
        raise MissingResults(_missing_message(spec, out, left, len(jobs)))
    docs = [decode_tables(v.doc) for v in verdicts]
    docs.sort(key=lambda d: (d["config"]["chi"], d["config"]["seed_index"]))
    return Sweep(spec.directory(root), tuple(docs))


def _missing_message(spec: SweepSpec, out: Path, problems: list[str], n: int) -> str:
    shown = "\n  ".join(problems[:5])
    more = f"\n  ... and {len(problems) - 5} more" if len(problems) > 5 else ""
    return (f"{len(problems)} of the {n} runs of the '{spec.name}' sweep are missing, invalid "
            f"or stale under {out}:\n  {shown}{more}\n"
            f"Produce them from the repository root with `{spec.make_target}`, then rerun.")


def load_paper(root: str | os.PathLike[str] | None = None, *, compute: bool = True,
               workers: int | None = None, current: bool = False) -> Sweep:
    """The paper's experiment (:data:`PAPER_SWEEP`), computed first if a run is unusable.

    About 15-30 s on two cores when nothing is stored; see :func:`load`.
    """
    return load(PAPER_SWEEP, root, compute=compute, workers=workers, current=current)


def load_seeds(root: str | os.PathLike[str] | None = None, *, current: bool = False) -> Sweep:
    """The 21-seed study (:data:`SEEDS_SWEEP`); never computed here.

    Raises
    ------
    MissingResults
        If any of its 189 runs is missing or unusable; the message says to run
        ``make sweep-seeds`` (a few minutes on two cores).
    """
    return load(SEEDS_SWEEP, root, compute=False, current=current)


def load_class(n: float, root: str | os.PathLike[str] | None = None, *,
               current: bool = False) -> Sweep:
    """The class study's sweep of plant order ``n`` (:data:`CLASS_SWEEPS`); never computed here.

    Raises
    ------
    ValueError
        If ``n`` is not an order of the study.
    MissingResults
        If a run is missing or unusable; the message says to run ``make sweep-class``.
    """
    if n not in CLASS_SWEEPS:
        raise ValueError(f"n must be one of the study's orders {sorted(CLASS_SWEEPS)}, got {n!r}")
    return load(CLASS_SWEEPS[n], root, compute=False, current=current)


def final_error(table: Mapping[str, NDArray], scenario: Scenario = PAPER_SCENARIO) -> NDArray:
    """``|y(t_end) - r|`` of every design of a tidy table, by the exact simulator.

    Parameters
    ----------
    table : mapping
        Columns ``kp``, ``ki``, ``lam`` and ``chi`` (e.g. :meth:`Sweep.table`);
        the plant and the predictor's model are the paper's ``1/(20 s + 1)**4``.
    scenario : Scenario
        Default the paper's (set point 1 at 5 s, load 5 at 500 s, 1000 s).

    Returns
    -------
    ndarray
        Distance of the output from the set point at the end of the run;
        ``inf`` for an unstable design. About 5 ms per design.
    """
    from fosp_utils.simulate import simulate

    out = np.empty(len(table["kp"]))
    for k, (kp, ki, lam, chi) in enumerate(zip(table["kp"], table["ki"], table["lam"],
                                               table["chi"], strict=True)):
        r = simulate(float(kp), float(ki), float(lam), float(chi), scenario=scenario)
        out[k] = abs(r.y[-1] - scenario.r) if r.stable else np.inf
    return out


def recovery_box(table: Mapping[str, NDArray], error: NDArray, tol: float = 0.05,
                 quantile: float = 0.75) -> Box:
    """The "reasonable region" as designs that recover from the load, in objective units.

    A design *recovers* if ``error`` (:func:`final_error`) is at most ``tol``
    (default 5 % of the unit set point): it has reached the set point again
    by the end of the run, which the paper's Fig. 7 design fails to do. The
    box runs from the pooled minimum of each objective over all finite rows
    to ``(largest ITAE of a recovering design, quantile of the energies of
    the recovering designs)``: the slow end is cut where recovery fails, the
    volatile end (the paper's Fig. 6) by the quantile.

    Raises
    ------
    ValueError
        If no design recovers.
    """
    if not 0.0 < quantile <= 1.0:
        raise ValueError(f"quantile must lie in (0, 1], got {quantile!r}")
    F = np.column_stack([np.asarray(table["itae"], float), np.asarray(table["energy"], float)])
    error = np.asarray(error, float)
    if error.shape != (len(F),):
        raise ValueError(f"error must have one value per row ({len(F)}), got {error.shape}")
    finite = np.isfinite(F).all(axis=1)
    ok = finite & (error <= tol)
    if not ok.any():
        raise ValueError(f"no design recovers to within tol={tol!r}")
    corner = (float(F[ok, 0].max()), float(np.quantile(F[ok, 1], quantile)))
    return Box(tuple(F[finite].min(axis=0)), corner)
