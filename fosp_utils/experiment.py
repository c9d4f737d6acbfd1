"""What a sweep computes: jobs, their seeds, the chi grid, the design space and the objectives.

A sweep is a set of jobs, one per ``(chi, seed index)``; every other setting
(objective, method, plant, model, scenario, bounds, GA settings) is shared.
A job's file name, folder and seed follow from the job alone, never from
run order, so its result does not depend on which other jobs run or where.

This is the lowest layer of the sweep: it imports none of
:mod:`fosp_utils.store`, :mod:`fosp_utils.executors`, :mod:`fosp_utils.sweep`,
:mod:`fosp_utils.cluster` or :mod:`fosp_utils.results`. The canonical JSON
encoding lives here because a job's folder name hashes it.

Objectives are one registry, :data:`OBJECTIVES`: an entry names a factory
``factory(job) -> f(X) -> F`` as ``"module:function"``, imported only when a
job runs (so that the test problems of :mod:`fosp_utils.toy_problems` are
not on the path of the paper's sweep). Adding an objective is one
:func:`register_objective` call; ``python -m fosp_utils sweep --help`` lists
the entries with their descriptions.
"""

from __future__ import annotations

import hashlib
import importlib
import json
import math
import os
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from fosp_utils.approx import ApproxSettings
from fosp_utils.models import CHI_MIN, Plant
from fosp_utils.moga import PAPER_SETTINGS, PAPER_SPACE, DesignSpace, GASettings, ObjectiveFn
from fosp_utils.scenario import PAPER_SCENARIO, Scenario
from fosp_utils.simulate import METHODS  # the one registry of simulation methods

__all__ = [
    "PAPER_CHIS",
    "PAPER_SPACE",
    "METHODS",
    "MAX_SEEDS",
    "MAX_SEED_INDEX",
    "Objective",
    "OBJECTIVES",
    "register_objective",
    "objective_entry",
    "objective_function",
    "Job",
    "JobGrid",
    "job_grid",
    "make_jobs",
    "job_seed",
    "canonical",
]

#: The paper's nine predictor orders (Sec. 4); the one chi grid of the package.
PAPER_CHIS: tuple[float, ...] = (0.2, 0.4, 0.6, 0.8, 1.0, 1.2, 1.4, 1.6, 1.8)
#: Largest number of seeds per chi of one sweep. A sweep keeps one outcome
#: per job in memory; 100,000 seeds of the paper's grid is 900,000 jobs,
#: years of computing on one machine.
MAX_SEEDS = 100_000
#: Largest seed index (file names carry it; the seed itself is hashed from it).
MAX_SEED_INDEX = 10**9


def canonical(obj: object) -> str:
    """Canonical JSON: sorted keys, no spaces, strict (no NaN or Infinity literal).

    The checksum of a result file and the hash in a job's folder name are
    SHA-256 digests of this text.
    """
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)


# ---------------------------------------------------------------------------
# Objectives


@dataclass(frozen=True)
class Objective:
    """One registered objective of the sweep.

    Parameters
    ----------
    name : str
        The value stored in a result file's ``config.objective`` (and so in
        the folder hash); never rename a registered one.
    factory : str
        ``"module:function"``; ``function(job)`` returns ``f(X) -> F``, the
        ``(m, 2)`` objectives of an ``(m, d)`` design matrix, ``inf`` for an
        unstable design.
    summary : str
        One line for ``sweep --help``.
    columns : tuple of str
        Names of the two objective columns in the result file.
    variables : tuple of str or None
        Design variables the factory needs, in order; ``None``: any box.
    aliases : tuple of str
        Other names accepted on the command line and by :class:`Job`.
    options : mapping
        Extra keyword arguments of the factory (e.g. which quantities of
        an evaluation it returns).
    """

    name: str
    factory: str
    summary: str
    columns: tuple[str, str] = ("itae", "energy")
    variables: tuple[str, ...] | None = None
    aliases: tuple[str, ...] = ()
    options: dict[str, object] = field(default_factory=dict)


#: Registered objectives by name (aliases resolve through :func:`objective_entry`).
OBJECTIVES: dict[str, Objective] = {}


def register_objective(entry: Objective) -> Objective:
    """Add ``entry`` to :data:`OBJECTIVES`.

    Raises
    ------
    ValueError
        If its name or an alias is already taken.
    """
    taken = set(OBJECTIVES) | {a for e in OBJECTIVES.values() for a in e.aliases}
    for n in (entry.name, *entry.aliases):
        if n in taken:
            raise ValueError(f"objective name {n!r} is already registered")
    OBJECTIVES[entry.name] = entry
    return entry


def objective_entry(name: str) -> Objective:
    """The registered objective called ``name`` (or having it as an alias).

    Raises
    ------
    ValueError
        If there is none.
    """
    if name in OBJECTIVES:
        return OBJECTIVES[name]
    for e in OBJECTIVES.values():
        if name in e.aliases:
            return e
    raise ValueError(f"objective must be one of {sorted(OBJECTIVES)}, got {name!r}")


def objective_function(job: Job) -> ObjectiveFn:
    """``f(X) -> F`` of ``job``'s objective (its factory module imported now)."""
    entry = objective_entry(job.objective)
    module, _, attr = entry.factory.partition(":")
    factory = getattr(importlib.import_module(module), attr)
    return factory(job, **entry.options)


register_objective(Objective(
    "evaluate", "fosp_utils.objectives:loop_objective",
    "the paper's problem: ITAE (s^2) and control energy integral of u^2 (s) of the exact "
    "or approximated loop on the job's plant and scenario",
    variables=("kp", "ki", "lam"), aliases=("paper",),
    options={"measures": ("itae", "energy")},
))
register_objective(Objective(
    "deviation", "fosp_utils.objectives:loop_objective",
    "a practitioner's problem: ITAE (s^2) and the energy of the control deviation from "
    "its steady value, integral of (u - u_ss)^2 (s), with u_ss = 0 before the set-point "
    "step, r/K after it and r/K - d after the load (the plant input is u + d); holding "
    "the load off costs nothing, so leaving it uncorrected is not rewarded",
    columns=("itae", "deviation_energy"), variables=("kp", "ki", "lam"),
    options={"measures": ("itae", "deviation_energy")},
))
register_objective(Objective(
    "zdt1", "fosp_utils.toy_problems:zdt1",
    "test problem: ZDT1 on the box mapped to [0, 1]^3 (known front, no simulator)",
))
register_objective(Objective(
    "toy", "fosp_utils.toy_problems:toy",
    "test problem: a cheap chi-dependent trade-off with an 'unstable' region (no simulator)",
))


# ---------------------------------------------------------------------------
# Jobs


def job_seed(engine: str, chi: float, seed_index: int) -> int:
    """Seed of a job, from its identity: 63 bits of SHA-256 of ``(engine, repr(chi), index)``."""
    key = json.dumps([engine, repr(float(chi)), int(seed_index)]).encode()
    return int.from_bytes(hashlib.sha256(key).digest()[:8], "big") >> 1


def _plant_dict(p: Plant) -> dict[str, float]:
    return {"K": p.K, "T": p.T, "n": p.n}


@dataclass(frozen=True)
class Job:
    """One ``(chi, seed index)`` run and everything it depends on.

    Parameters
    ----------
    chi : float
        Predictor order, ``0 < chi <= n`` of the predictor's model.
    seed_index : int
        Replicate number, ``0 <= seed_index <= MAX_SEED_INDEX``; the seed
        itself is :func:`job_seed`.
    settings : GASettings
    space : DesignSpace
    method : {"exact", "approx"}
        Simulation method of the simulator-based objectives.
    objective : str
        A name (or alias) of :data:`OBJECTIVES`; ``"evaluate"`` is the
        paper's problem. Stored by its registered name.
    plant : Plant
        The plant.
    scenario : Scenario
    model : Plant or None
        The predictor's model; ``None`` (default): the plant, a perfect model.
    approx : ApproxSettings or None
        How ``method="approx"`` approximates the fractional blocks; ``None``
        (default): the simulator's default fit. Only allowed with
        ``method="approx"``.
    """

    chi: float
    seed_index: int = 0
    settings: GASettings = PAPER_SETTINGS
    space: DesignSpace = PAPER_SPACE
    method: str = "exact"
    objective: str = "evaluate"
    plant: Plant = field(default_factory=Plant)
    scenario: Scenario = PAPER_SCENARIO
    model: Plant | None = None
    approx: ApproxSettings | None = None

    def __post_init__(self) -> None:
        for name, cls in (("plant", Plant), ("scenario", Scenario), ("space", DesignSpace),
                          ("settings", GASettings)):
            if not isinstance(getattr(self, name), cls):
                raise ValueError(f"{name} must be a {cls.__name__}, "
                                 f"got {type(getattr(self, name)).__name__}")
        if self.model is not None and not isinstance(self.model, Plant):
            raise ValueError(f"model must be a Plant or None, got {type(self.model).__name__}")
        if self.approx is not None:
            if not isinstance(self.approx, ApproxSettings):
                raise ValueError("approx must be a fosp_utils.approx.ApproxSettings or None, "
                                 f"got {type(self.approx).__name__}")
            if self.method != "approx":
                raise ValueError(f"approx settings need method='approx', got {self.method!r}")
        n = (self.model or self.plant).n
        try:
            chi = float(self.chi)
        except (TypeError, ValueError) as e:
            raise ValueError(f"chi must be a number, got {self.chi!r}") from e
        if isinstance(self.chi, bool) or not (math.isfinite(chi) and CHI_MIN < chi <= n):
            raise ValueError(
                f"chi must lie in ({CHI_MIN}, {n}] (the model order), got {self.chi!r}"
            )
        object.__setattr__(self, "chi", chi)
        if isinstance(self.seed_index, bool) or not isinstance(self.seed_index, int) or not (
            0 <= self.seed_index <= MAX_SEED_INDEX
        ):
            raise ValueError(f"seed_index must be an integer in [0, {MAX_SEED_INDEX}], "
                             f"got {self.seed_index!r}")
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {self.method!r}")
        if not isinstance(self.objective, str):
            raise ValueError(f"objective must be a string, got {self.objective!r}")
        entry = objective_entry(self.objective)
        object.__setattr__(self, "objective", entry.name)
        if entry.variables is not None and self.space.names != entry.variables:
            raise ValueError(f"bounds must name {entry.variables} for objective "
                             f"{entry.name!r}, got {self.space.names}")

    @property
    def seed(self) -> int:
        """The run's seed, from ``(engine, chi, seed_index)``."""
        return job_seed(self.settings.engine, self.chi, self.seed_index)

    def shared_config(self) -> dict[str, object]:
        """Configuration shared by all jobs of a sweep (everything but chi and seed).

        ``model`` appears only when it is not the plant, and ``approx`` only
        when set, so that earlier sweeps keep the folder hash they had before
        these were selectable.
        """
        sc = self.scenario
        cfg: dict[str, object] = {
            "objective": self.objective,
            "method": self.method,
            "plant": _plant_dict(self.plant),
        }
        if self.model is not None and self.model != self.plant:
            cfg["model"] = _plant_dict(self.model)
        if self.approx is not None:
            a = self.approx
            cfg["approx"] = {"method": a.method, "wb": a.wb, "wh": a.wh, "order": a.order}
        cfg |= {
            "scenario": {"t_r": sc.t_r, "r": sc.r, "t_d": sc.t_d, "d": sc.d,
                         "t_end": sc.t_end, "dt": sc.dt},
            "bounds": self.space.as_dict(),
            "settings": self.settings.as_dict(),
        }
        return cfg

    def config(self) -> dict[str, object]:
        """The full configuration stored in the result file."""
        return {"chi": self.chi, "seed_index": self.seed_index, **self.shared_config()}

    @property
    def tag(self) -> str:
        """Directory name: ``<engine>-<method>-<objective>-<hash of the shared config>``."""
        h = hashlib.sha256(canonical(self.shared_config()).encode()).hexdigest()[:10]
        return f"{self.settings.engine}-{self.method}-{self.objective}-{h}"

    @property
    def filename(self) -> str:
        """``chi<repr(chi)>_seed<NNN>.json``."""
        return f"chi{self.chi!r}_seed{self.seed_index:03d}.json"

    def path(self, out: str | os.PathLike[str]) -> Path:
        """Where this job's result lives under ``out``."""
        return Path(out) / self.tag / self.filename


def _check_count(name: str, value: object, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise ValueError(f"{name} must be an integer in [{lo}, {hi}], got {value!r}")
    return value


@dataclass(frozen=True)
class JobGrid:
    """The jobs of every ``(chi, seed index)``, chi-major, generated lazily.

    ``len(grid)`` is known up front; iterating builds one :class:`Job` at a
    time, so a large grid costs no memory until it runs.
    """

    chis: tuple[float, ...]
    seeds: int
    first_seed: int = 0
    common: dict[str, object] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.chis) * self.seeds

    def __iter__(self) -> Iterator[Job]:
        for c in self.chis:
            for k in range(self.seeds):
                yield Job(chi=c, seed_index=self.first_seed + k, **self.common)  # type: ignore[arg-type]


def job_grid(
    chis: Iterable[float] = PAPER_CHIS,
    seeds: int = 1,
    *,
    first_seed: int = 0,
    **common: object,
) -> JobGrid:
    """A lazy :class:`JobGrid`; ``common`` goes to :class:`Job`.

    Raises
    ------
    ValueError
        If ``seeds`` is not in ``[1, MAX_SEEDS]``, the seed indices leave
        ``[0, MAX_SEED_INDEX]``, a chi is repeated, or a job is invalid
        (the first job of each chi is built here to check it).
    """
    _check_count("seeds", seeds, 1, MAX_SEEDS)
    _check_count("first_seed", first_seed, 0, MAX_SEED_INDEX - seeds + 1)
    try:
        chis = tuple(float(c) for c in chis)
    except (TypeError, ValueError) as e:
        raise ValueError(f"chi values must be numbers, got {chis!r}") from e
    if not chis:
        raise ValueError("chi: give at least one value")
    if len(set(chis)) != len(chis):
        raise ValueError(f"chi values must be distinct, got {list(chis)}")
    for c in chis:
        Job(chi=c, seed_index=first_seed, **common)  # type: ignore[arg-type]
    return JobGrid(chis, seeds, first_seed, dict(common))


def make_jobs(
    chis: Iterable[float] = PAPER_CHIS,
    seeds: int = 1,
    *,
    first_seed: int = 0,
    **common: object,
) -> list[Job]:
    """The jobs of :func:`job_grid` as a list (for small sweeps)."""
    return list(job_grid(chis, seeds, first_seed=first_seed, **common))
