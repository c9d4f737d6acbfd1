"""Tune the structure for any plant of the class from a TOML configuration.

``python -m fosp_utils tune CONFIG.toml --out DIR`` (:mod:`fosp_utils.cli_tune`)
reads a configuration (:func:`load_config`), runs the MO-GA sweep over chi on
its plant and scenario with the sweep machinery (:func:`fosp_utils.sweep.run_sweep`:
the same engines, executors, resume rule and atomic result files), pools the
archives of every ``(chi, seed)`` run, chooses one design by a stated rule
(:func:`choose`) and writes a report (:func:`write_report`).

The configuration
-----------------
Four tables; every key is optional except the plant::

    [plant]            # either K, T, n (and optional L = 0) ...
    K = 2.0            # gain, non-zero
    T = 10.0           # time constant, s, > 0
    n = 3.5            # real order, > 0
    # data = "step.csv"  ... or a step test, identified first; the path is
    #                    relative to the configuration file
    [scenario]         # defaults: the paper's
    t_r = 5.0          # set-point step time, s
    r = 1.0            # set-point step size
    t_d = 500.0        # input-disturbance step time, s
    d = 5.0            # input-disturbance step size
    t_end = 1000.0     # horizon, s
    dt = 0.125         # time grid, s
    [search]
    chi = [0.4, 0.8, 1.2, 1.6]   # each in (0, min(2, n)), distinct
    engine = "nsga2"   # or "gamultiobj" (default)
    pop = 30           # population, [4, 100000]
    gens = 20          # generations, [0, 100000]
    seeds = 1          # seeds per chi, [1, 100000]
    objective = "evaluate"  # a name of fosp_utils.experiment.OBJECTIVES
    method = "exact"   # or "approx" (the paper's rational route)
    kp = [0.01, 20.0]  # search box of each variable (default the paper's)
    ki = [0.001, 2.0]
    lam = [0.01, 1.99]  # inside (0, 2)
    [choose]
    rule = "knee"      # or: energy_budget = 6000.0
    max_final_error = 0.05  # optional: only designs with |y(t_end) - r| <= this

The loop has no dead time, so ``L`` other than 0 is refused: identify a step
test with the delay-free model (``data`` does this: ``identify(...,
delay=False)``, whose order absorbs the dead time), or approximate the dead
time by extra lag order yourself. Any violation (an unknown table or key, a
wrong type, a value out of range) raises :class:`ConfigError`, a
``ValueError`` whose message names the key and its allowed range; the
command exits with status 2.

Choice rules
------------
Both act on the pooled archive, the union of the archives (every
non-dominated design met) of all runs, finite points only. With
``max_final_error = e`` (output units), only the designs whose exact output
ends within ``e`` of the set point, ``|y(t_end) - r| <= e``, are candidates:
ITAE and energy alone reward designs whose fractional integral action
(small ``lam``) leaves the load disturbance uncorrected for hundreds of
seconds, and this filter removes them (about 5 ms of simulation per design).

``knee``
    Normalise each objective of the pooled non-dominated set to [0, 1] by
    its minimum and maximum over that set. The knee is the design farthest
    from the straight line through the two extremes (the smallest-ITAE and
    the smallest-energy design), on the inner side. It is the point where
    the trade-off turns: a little more energy buys little ITAE beyond it.
    It acts on the two columns of the objective that was minimised. When
    no design lies inside the chord (a concave front), it returns the
    smallest-ITAE extreme.
``energy_budget = X``
    The design with the smallest ITAE among those whose control energy
    ``∫u² dt`` (s) is at most ``X``, ITAE and energy being those of
    :func:`fosp_utils.simulate.evaluate` (exact method) on the
    configuration's plant and scenario. No such design: a ``ValueError``
    naming the smallest energy found.

``chosen.itae`` and ``chosen.energy`` of the report are always re-computed
by :func:`fosp_utils.simulate.evaluate` on the configuration's plant and
scenario; with the default objective and method they equal the archive's
values exactly.
"""

from __future__ import annotations

import io
import json
import math
import os
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from fosp_utils import selection
from fosp_utils.experiment import (
    MAX_SEEDS,
    METHODS,
    OBJECTIVES,
    JobGrid,
    job_grid,
    objective_entry,
)
from fosp_utils.models import Plant
from fosp_utils.moga import ENGINES, PAPER_SPACE, DesignSpace, GASettings, nondominated_mask
from fosp_utils.scenario import PAPER_SCENARIO, Scenario
from fosp_utils.store import write_atomic

__all__ = [
    "ConfigError",
    "TuneConfig",
    "Choice",
    "TuneResult",
    "load_config",
    "parse_config",
    "config_jobs",
    "pooled_archive",
    "knee_index",
    "best_under_budget",
    "choose",
    "candidates",
    "final_errors",
    "per_chi",
    "build_report",
    "load_docs",
    "tune",
    "write_report",
    "REPORT_SCHEMA",
    "MAX_POP",
    "MAX_GENS",
]

REPORT_SCHEMA = "fosp_utils.tune/report"
REPORT_VERSION = 1
#: Upper bounds of the GA's counts (those of the sweep command).
MAX_POP = 100_000
MAX_GENS = 100_000
#: Largest predictor order searched: the paper's grid stops below 2.
CHI_CAP = 2.0

_TABLES = ("plant", "scenario", "search", "choose")
_PLANT_KEYS = ("K", "T", "n", "L", "data")
_SCENARIO_KEYS = ("t_r", "r", "t_d", "d", "t_end", "dt")
_SEARCH_KEYS = ("chi", "engine", "pop", "gens", "seeds", "objective", "method",
                "kp", "ki", "lam")
_CHOOSE_KEYS = ("rule", "energy_budget", "max_final_error")
RULES = ("knee", "energy_budget")


class ConfigError(ValueError):
    """A configuration key is unknown, of the wrong type or out of range."""


@dataclass(frozen=True)
class TuneConfig:
    """A validated tuning configuration.

    Attributes
    ----------
    plant : Plant
        The plant, given or identified (delay-free).
    scenario : Scenario
    chis : tuple of float
        Predictor orders, each in ``(0, min(2, n))``.
    settings : GASettings
    seeds : int
    objective : str
        Registered name (aliases resolved).
    method : {"exact", "approx"}
    space : DesignSpace
    rule : {"knee", "energy_budget"}
    energy_budget : float or None
        Energy budget in s (``rule == "energy_budget"``).
    max_final_error : float or None
        Candidates must end with ``|y(t_end) - r|`` at most this (output
        units); None: no filter.
    identification : dict or None
        ``Identification.as_dict()`` plus ``data`` (the path as written in
        the configuration) and ``delay`` (False), when the plant came from
        a step test.
    source : str
        File name of the configuration (for the report).
    """

    plant: Plant
    scenario: Scenario = PAPER_SCENARIO
    chis: tuple[float, ...] = (0.4, 0.8, 1.2, 1.6)
    settings: GASettings = field(default_factory=GASettings)
    seeds: int = 1
    objective: str = "evaluate"
    method: str = "exact"
    space: DesignSpace = PAPER_SPACE
    rule: str = "knee"
    energy_budget: float | None = None
    max_final_error: float | None = None
    identification: dict | None = None
    source: str = ""


# ---------------------------------------------------------------------------
# Parsing


def _type_name(v: object) -> str:
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string",
            list: "an array", dict: "a table"}.get(type(v), type(v).__name__)


def _number(key: str, v: object, lo: float = -math.inf, hi: float = math.inf, *,
            lo_open: bool = False, hi_open: bool = False, nonzero: bool = False) -> float:
    rng = (f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
           if (math.isfinite(lo) or math.isfinite(hi)) else "a finite number")
    if nonzero:
        rng = "a finite non-zero number"
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise ConfigError(f"{key} must be a number ({rng}), got {_type_name(v)} {v!r}")
    x = float(v)
    bad = (not math.isfinite(x) or x < lo or x > hi or (lo_open and x == lo)
           or (hi_open and x == hi) or (nonzero and x == 0.0))
    if bad:
        raise ConfigError(f"{key} must be {'in ' if not nonzero else ''}{rng}, got {v!r}")
    return x


def _integer(key: str, v: object, lo: int, hi: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise ConfigError(f"{key} must be an integer in [{lo}, {hi}], got {_type_name(v)} {v!r}")
    if not lo <= v <= hi:
        raise ConfigError(f"{key} must be an integer in [{lo}, {hi}], got {v}")
    return v


def _string(key: str, v: object, allowed: Sequence[str]) -> str:
    if not isinstance(v, str) or v not in allowed:
        got = f"{_type_name(v)} {v!r}" if not isinstance(v, str) else repr(v)
        raise ConfigError(f"{key} must be one of {', '.join(map(repr, allowed))}, got {got}")
    return v


def _table(doc: Mapping, name: str, keys: Sequence[str]) -> dict:
    t = doc.get(name, {})
    if not isinstance(t, dict):
        raise ConfigError(f"[{name}] must be a table, got {_type_name(t)}")
    for k in t:
        if k not in keys:
            raise ConfigError(f"[{name}] has an unknown key {k!r}; allowed keys: "
                              f"{', '.join(keys)}")
    return t


def _plant(t: dict, base: Path | None) -> tuple[Plant, dict | None]:
    if "data" in t:
        others = [k for k in t if k != "data"]
        if others:
            raise ConfigError(f"[plant] data replaces K, T, n and L; remove {', '.join(others)}")
        data = t["data"]
        if not isinstance(data, str) or not data.strip():
            raise ConfigError(f"[plant] data must be a string, the path of a CSV step test "
                              f"(t,u,y), got {_type_name(data)} {data!r}")
        from fosp_utils.cli_identify import read_step_test
        from fosp_utils.identify import identify

        path = Path(data) if base is None else base / data
        try:
            tt, u, y = read_step_test(path)
            res = identify(tt, u, y, delay=False)
        except ValueError as e:
            raise ConfigError(f"[plant] data = {data!r}: {e}") from None
        ident = {"data": data, "delay": False, **res.as_dict()}
        return Plant(K=res.K, T=res.T, n=res.n), ident
    missing = [k for k in ("K", "T", "n") if k not in t]
    if missing:
        raise ConfigError(f"[plant] needs K, T and n (or data = \"step.csv\"); missing "
                          f"{', '.join(missing)}")
    K = _number("[plant] K", t["K"], nonzero=True)
    T = _number("[plant] T", t["T"], 0.0, lo_open=True)
    n = _number("[plant] n", t["n"], 0.0, lo_open=True)
    if "L" in t:
        L = _number("[plant] L", t["L"], 0.0)
        if L != 0.0:
            raise ConfigError(f"[plant] L must be 0 (allowed range [0, 0]), got {t['L']!r}: "
                              "the loop and its predictor have no dead time; identify the "
                              "plant with the delay-free model (data = ..., or "
                              "identify --no-delay), whose order absorbs it")
    return Plant(K=K, T=T, n=n), None


def _scenario(t: dict) -> Scenario:
    S = PAPER_SCENARIO
    vals = {}
    for k in _SCENARIO_KEYS:
        v = t.get(k, getattr(S, k))
        vals[k] = _number(f"[scenario] {k}", v)
    if vals["dt"] <= 0:
        raise ConfigError(f"[scenario] dt must be in (0, inf) s, got {vals['dt']!r}")
    try:
        return Scenario(**vals)
    except ValueError as e:
        raise ConfigError(f"[scenario] {e}") from None


def _bounds(t: dict) -> DesignSpace:
    lows, highs = [], []
    for i, name in enumerate(PAPER_SPACE.names):
        lo, hi = PAPER_SPACE.lower[i], PAPER_SPACE.upper[i]
        if name in t:
            v = t[name]
            allowed = "(0, 2)" if name == "lam" else "(0, inf)"
            if not (isinstance(v, list) and len(v) == 2):
                raise ConfigError(f"[search] {name} must be an array [lower, upper] inside "
                                  f"{allowed}, got {_type_name(v)} {v!r}")
            lo = _number(f"[search] {name}[0]", v[0], 0.0, 2.0 if name == "lam" else math.inf,
                         lo_open=True, hi_open=True)
            hi = _number(f"[search] {name}[1]", v[1], 0.0, 2.0 if name == "lam" else math.inf,
                         lo_open=True, hi_open=True)
            if not lo < hi:
                raise ConfigError(f"[search] {name} must have lower < upper, got {v!r}")
        lows.append(lo)
        highs.append(hi)
    return DesignSpace(PAPER_SPACE.names, tuple(lows), tuple(highs))


def parse_config(doc: Mapping, base: str | os.PathLike[str] | None = None,
                 source: str = "") -> TuneConfig:
    """Validate a parsed TOML document into a :class:`TuneConfig`.

    Parameters
    ----------
    doc : mapping
        As returned by :func:`tomllib.load`.
    base : path or None
        Folder against which ``[plant] data`` is resolved (the configuration
        file's folder); None: the working directory.
    source : str
        Name recorded in the report.

    Raises
    ------
    ConfigError
        Naming the key and its allowed range.
    """
    for k in doc:
        if k not in _TABLES:
            raise ConfigError(f"unknown table or key {k!r} at the top level; allowed tables: "
                              f"{', '.join('[' + t + ']' for t in _TABLES)}")
    if "plant" not in doc:
        raise ConfigError("[plant] is required: K, T and n, or data = \"step.csv\"")
    plant, ident = _plant(_table(doc, "plant", _PLANT_KEYS), None if base is None else Path(base))
    scenario = _scenario(_table(doc, "scenario", _SCENARIO_KEYS))
    s = _table(doc, "search", _SEARCH_KEYS)
    cap = min(CHI_CAP, plant.n)
    chis_raw = s.get("chi", [0.4, 0.8, 1.2, 1.6])
    if not isinstance(chis_raw, list) or not chis_raw:
        raise ConfigError(f"[search] chi must be a non-empty array of numbers in (0, {cap:g}), "
                          f"got {_type_name(chis_raw)} {chis_raw!r}")
    chis = tuple(_number("[search] chi", c, 0.0, cap, lo_open=True, hi_open=True)
                 for c in chis_raw)
    if len(set(chis)) != len(chis):
        raise ConfigError(f"[search] chi values must be distinct, got {list(chis_raw)}")
    engine = _string("[search] engine", s.get("engine", "gamultiobj"), sorted(ENGINES))
    pop = _integer("[search] pop", s.get("pop", 30), 4, MAX_POP)
    gens = _integer("[search] gens", s.get("gens", 20), 0, MAX_GENS)
    seeds = _integer("[search] seeds", s.get("seeds", 1), 1, MAX_SEEDS)
    names = sorted({n for e in OBJECTIVES.values() for n in (e.name, *e.aliases)})
    objective = objective_entry(_string("[search] objective", s.get("objective", "evaluate"),
                                        names)).name
    method = _string("[search] method", s.get("method", "exact"), METHODS)
    space = _bounds(s)
    c = _table(doc, "choose", _CHOOSE_KEYS)
    if "rule" in c and "energy_budget" in c:
        raise ConfigError("[choose] give either rule = \"knee\" or energy_budget = X, not both")
    budget = None
    if "energy_budget" in c:
        rule = "energy_budget"
        budget = _number("[choose] energy_budget", c["energy_budget"], 0.0, lo_open=True)
    else:
        rule = _string("[choose] rule", c.get("rule", "knee"), ("knee",))
    tol = None
    if "max_final_error" in c:
        tol = _number("[choose] max_final_error", c["max_final_error"], 0.0, lo_open=True)
    return TuneConfig(plant=plant, scenario=scenario, chis=chis,
                      settings=GASettings(engine=engine, pop_size=pop, generations=gens),
                      seeds=seeds, objective=objective, method=method, space=space, rule=rule,
                      energy_budget=budget, max_final_error=tol, identification=ident,
                      source=source)


def load_config(path: str | os.PathLike[str]) -> TuneConfig:
    """Read and validate a TOML configuration file (see the module docstring).

    Raises
    ------
    ConfigError
        If the file cannot be read, is not TOML, or a key is invalid.
    """
    path = Path(path)
    try:
        with path.open("rb") as fh:
            doc = tomllib.load(fh)
    except OSError as e:
        raise ConfigError(f"cannot read {path}: {e.strerror or e}") from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path} is not valid TOML: {e}") from None
    return parse_config(doc, base=path.parent, source=path.name)


def config_jobs(cfg: TuneConfig) -> JobGrid:
    """The sweep's jobs: every ``(chi, seed index)`` of the configuration."""
    return job_grid(cfg.chis, cfg.seeds, settings=cfg.settings, space=cfg.space,
                    method=cfg.method, objective=cfg.objective, plant=cfg.plant,
                    scenario=cfg.scenario)


# ---------------------------------------------------------------------------
# Choosing


def pooled_archive(docs: Sequence[Mapping]) -> dict[str, NDArray]:
    """The archives of result documents stacked into one table, finite rows only.

    Columns ``chi``, ``seed_index``, the design variables and the two
    objective columns of the documents.
    """
    from fosp_utils.results import Sweep

    table = Sweep(Path("."), tuple(docs)).table("archive")
    cols = _columns(docs[0])
    ok = np.all(np.isfinite(np.column_stack([table[c] for c in cols])), axis=1)
    return {k: v[ok] for k, v in table.items()}


def _columns(doc: Mapping) -> list[str]:
    return list(objective_entry(doc["config"]["objective"]).columns)


def knee_index(f1: NDArray, f2: NDArray) -> int:
    """Index of the knee of a set of points (see the module docstring).

    Only the non-dominated points are candidates. Each objective is
    normalised to [0, 1] over them; the knee maximises the distance to the
    line through the two extremes, on the side of the origin. Ties (and a
    set of one or two points, or a concave front, where only the extremes
    reach distance 0) go to the smaller ``f1``.

    Parameters
    ----------
    f1, f2 : ndarray
        Finite objective values, both minimised.
    """
    f1, f2 = np.asarray(f1, dtype=float), np.asarray(f2, dtype=float)
    if f1.size == 0:
        raise ValueError("knee: no finite design to choose from")
    nd = np.flatnonzero(nondominated_mask(np.column_stack([f1, f2])))
    x, y = f1[nd], f2[nd]
    sx, sy = np.ptp(x), np.ptp(y)
    x = (x - x.min()) / sx if sx > 0 else np.zeros_like(x)
    y = (y - y.min()) / sy if sy > 0 else np.zeros_like(y)
    a, b = np.argmin(x), np.argmin(y)  # the two extremes
    (xa, ya), (xb, yb) = (x[a], y[a]), (x[b], y[b])
    # Signed distance to the chord from A to B, positive towards the origin.
    norm = math.hypot(xb - xa, yb - ya)
    dist = ((xb - xa) * (ya - y) - (yb - ya) * (xa - x)) / norm if norm > 0 else -x
    order = np.lexsort((f1[nd], -np.round(dist, 12)))
    return int(nd[order[0]])


def best_under_budget(itae: NDArray, energy: NDArray, budget: float) -> int:
    """Index of the smallest ITAE among designs with ``energy <= budget``
    (:func:`fosp_utils.selection.best_under_budget`, the book's one rule).

    Raises
    ------
    ValueError
        If no finite design meets the budget (names the smallest energy).
    """
    i = selection.best_under_budget(itae, energy, budget)
    if i is None:
        energy = np.asarray(energy, dtype=float)
        finite = energy[np.isfinite(energy)]
        least = f"{finite.min():.6g}" if finite.size else "none (no stable design)"
        raise ValueError(f"[choose] energy_budget = {budget:g}: no design found has energy "
                         f"<= the budget; the smallest energy found is {least} s")
    return i


@dataclass(frozen=True)
class Choice:
    """The chosen design and how it was chosen.

    ``itae``/``energy``/``stable`` are from :func:`fosp_utils.simulate.evaluate`
    on the configuration's plant and scenario; ``objectives`` are the
    design's values in the archive (the minimised objective's columns).
    """

    kp: float
    ki: float
    lam: float
    chi: float
    seed_index: int
    itae: float
    energy: float
    stable: bool
    objectives: dict[str, float]
    rule: str
    final_error: float

    def as_dict(self) -> dict:
        """The report's ``chosen`` object."""
        return {"kp": self.kp, "ki": self.ki, "lam": self.lam, "chi": self.chi,
                "itae": self.itae, "energy": self.energy, "stable": self.stable,
                "final_error": self.final_error, "seed_index": self.seed_index,
                "objectives": self.objectives}


def _exact_measures(cfg: TuneConfig, table: Mapping[str, NDArray]) -> tuple[NDArray, NDArray]:
    """Exact ITAE and energy of every row (the archive's own when they are exactly those)."""
    if objective_entry(cfg.objective).columns == ("itae", "energy") and \
            cfg.objective == "evaluate" and cfg.method == "exact":
        return np.asarray(table["itae"], float), np.asarray(table["energy"], float)
    from fosp_utils.simulate import evaluate

    out = np.empty((len(table["chi"]), 2))
    for i, (kp, ki, lam, chi) in enumerate(zip(table["kp"], table["ki"], table["lam"],
                                               table["chi"], strict=True)):
        ev = evaluate(float(kp), float(ki), float(lam), float(chi), plant=cfg.plant,
                      scenario=cfg.scenario)
        out[i] = (ev.itae, ev.energy) if ev.stable else (math.inf, math.inf)
    return out[:, 0], out[:, 1]


def final_errors(cfg: TuneConfig, table: Mapping[str, NDArray]) -> NDArray:
    """``|y(t_end) - r|`` of every row on the configuration's plant and scenario (exact)."""
    from fosp_utils.simulate import simulate

    out = np.empty(len(table["chi"]))
    for i, (kp, ki, lam, chi) in enumerate(zip(table["kp"], table["ki"], table["lam"],
                                               table["chi"], strict=True)):
        r = simulate(float(kp), float(ki), float(lam), float(chi), plant=cfg.plant,
                     scenario=cfg.scenario)
        out[i] = abs(r.y[-1] - cfg.scenario.r) if r.stable else math.inf
    return out


def candidates(cfg: TuneConfig, table: Mapping[str, NDArray]) -> dict[str, NDArray]:
    """The rows the rule may choose: all, or those within ``max_final_error``.

    Adds a column ``final_error`` when the filter is on.

    Raises
    ------
    ValueError
        If no row is left.
    """
    if len(table["chi"]) == 0:
        raise ValueError("no finite design in the archives: every design found was unstable")
    if cfg.max_final_error is None:
        return dict(table)
    err = final_errors(cfg, table)
    ok = err <= cfg.max_final_error
    if not ok.any():
        raise ValueError(f"[choose] max_final_error = {cfg.max_final_error:g}: no design ends "
                         f"that close to the set point; the closest ends {err.min():.3g} away")
    return {**{k: v[ok] for k, v in table.items()}, "final_error": err[ok]}


def choose(cfg: TuneConfig, table: Mapping[str, NDArray]) -> Choice:
    """Apply the configuration's rule to a pooled archive (:func:`pooled_archive`)."""
    from fosp_utils.simulate import evaluate

    cols = list(objective_entry(cfg.objective).columns)
    table = candidates(cfg, table)
    if cfg.rule == "knee":
        i = knee_index(table[cols[0]], table[cols[1]])
    else:
        itae, energy = _exact_measures(cfg, table)
        i = best_under_budget(itae, energy, float(cfg.energy_budget))  # type: ignore[arg-type]
    kp, ki, lam, chi = (float(table[k][i]) for k in ("kp", "ki", "lam", "chi"))
    ev = evaluate(kp, ki, lam, chi, plant=cfg.plant, scenario=cfg.scenario)
    err = final_errors(cfg, {"kp": np.array([kp]), "ki": np.array([ki]),
                             "lam": np.array([lam]), "chi": np.array([chi])})[0]
    return Choice(kp, ki, lam, chi, int(table["seed_index"][i]), float(ev.itae),
                  float(ev.energy), bool(ev.stable), {c: float(table[c][i]) for c in cols},
                  cfg.rule, float(err))


# ---------------------------------------------------------------------------
# Running and reporting


@dataclass(frozen=True)
class TuneResult:
    """What :func:`tune` produced: the chosen design, the report and the sweep's outcome."""

    choice: Choice
    report: dict
    sweep: object
    directory: Path


def _num(v: float) -> float | str:
    return v if math.isfinite(v) else ("inf" if v > 0 else "-inf") if not math.isnan(v) \
        else "nan"


def _clean(x: object) -> object:
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_clean(v) for v in x]
    if isinstance(x, float):
        return _num(x)
    return x


def per_chi(table: Mapping[str, NDArray], cols: Sequence[str]) -> list[dict]:
    """Per chi: designs in the pooled archive, its non-dominated count and the extremes."""
    rows = []
    for c in sorted(set(table["chi"].tolist())):
        m = table["chi"] == c
        F = np.column_stack([table[cols[0]][m], table[cols[1]][m]])
        rows.append({"chi": c, "n_archive": int(m.sum()),
                     "n_front": int(nondominated_mask(F).sum()),
                     f"min_{cols[0]}": float(F[:, 0].min()),
                     f"min_{cols[1]}": float(F[:, 1].min())})
    return rows


def build_report(cfg: TuneConfig, choice: Choice, table: Mapping[str, NDArray],
                 tag: str) -> dict:
    """The ``report.json`` document (deterministic: no times, no absolute paths)."""
    cols = list(objective_entry(cfg.objective).columns)
    sc = cfg.scenario
    if cfg.rule == "knee":
        rule = {"rule": "knee", "definition": "largest distance, towards the origin, to the "
                "line through the two extremes of the pooled non-dominated archive, each "
                f"objective ({cols[0]}, {cols[1]}) normalised to [0, 1] over that set"}
    else:
        rule = {"rule": "energy_budget", "energy_budget": cfg.energy_budget,
                "definition": "smallest exact ITAE among the pooled archive's designs with "
                              "exact energy <= energy_budget"}
    if cfg.max_final_error is not None:
        rule["max_final_error"] = cfg.max_final_error
        rule["definition"] += (f", among the designs with |y(t_end) - r| <= "
                               f"{cfg.max_final_error:g}")
    F = np.column_stack([table[cols[0]], table[cols[1]]])
    doc = {
        "schema": REPORT_SCHEMA,
        "version": REPORT_VERSION,
        "config": cfg.source,
        "plant": {"K": cfg.plant.K, "T": cfg.plant.T, "n": cfg.plant.n, "L": 0.0},
        "plant_source": "identified" if cfg.identification else "config",
        "identification": cfg.identification,
        "scenario": {"t_r": sc.t_r, "r": sc.r, "t_d": sc.t_d, "d": sc.d, "t_end": sc.t_end,
                     "dt": sc.dt},
        "search": {"chi": list(cfg.chis), "engine": cfg.settings.engine,
                   "pop": cfg.settings.pop_size, "gens": cfg.settings.generations,
                   "seeds": cfg.seeds, "objective": cfg.objective, "method": cfg.method,
                   "bounds": cfg.space.as_dict()},
        "results": tag,
        "archive": {"n_designs": int(len(F)), "n_nondominated": int(nondominated_mask(F).sum()),
                    "columns": cols},
        "per_chi": per_chi(table, cols),
        "choose": rule,
        "chosen": choice.as_dict(),
        "figures": {"fronts": "fronts.png", "response": "response.png"},
    }
    return _clean(doc)  # type: ignore[return-value]


def _fronts_figure(cfg: TuneConfig, table: Mapping[str, NDArray], choice: Choice) -> bytes:
    import matplotlib as mpl
    from matplotlib.figure import Figure

    from fosp_utils.plotting import BOOK_RC, plot_pareto_fronts

    cols = list(objective_entry(cfg.objective).columns)
    with mpl.rc_context(BOOK_RC):
        fig = Figure(figsize=(7.0, 4.2))
        ax = fig.subplots()
        fronts = {}
        for c in sorted(set(table["chi"].tolist())):
            m = table["chi"] == c
            F = np.column_stack([table[cols[0]][m], table[cols[1]][m]])
            nd = nondominated_mask(F)
            fronts[c] = (F[nd, 0], F[nd, 1])
        plot_pareto_fronts(fronts, ax=ax, j1_scale=1.0)
        ax.plot([choice.objectives[cols[0]]], [choice.objectives[cols[1]]], marker="*",
                ms=14, color="k", linestyle="none", zorder=5, label="chosen")
        ax.set_xscale("log")
        ax.set_yscale("log")
        if cols != ["itae", "energy"]:
            ax.set_xlabel(cols[0])
            ax.set_ylabel(cols[1])
        ax.legend(ncols=1)
        ax.set_title(f"pooled archive fronts, {cfg.seeds} seed(s) per χ; ★ {choice.rule}")
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=120, metadata={"Software": None})
    return buf.getvalue()


def _response_figure(cfg: TuneConfig, choice: Choice) -> bytes:
    import matplotlib as mpl
    from matplotlib.figure import Figure

    from fosp_utils.plotting import BOOK_RC, chi_color, plot_control, plot_exact, plot_setpoint
    from fosp_utils.simulate import simulate

    r = simulate(choice.kp, choice.ki, choice.lam, choice.chi, plant=cfg.plant,
                 scenario=cfg.scenario)
    with mpl.rc_context(BOOK_RC):
        fig = Figure(figsize=(7.0, 4.6))
        ax, axu = fig.subplots(2, 1, sharex=True, height_ratios=[3, 2])
        plot_setpoint(r.t, r.r, ax=ax, label="set point")
        plot_exact(r.t, r.y, ax=ax, color=chi_color(choice.chi), label="y (exact loop)")
        ax.set_ylabel("y")
        ax.legend()
        ax.set_title(f"chosen: kp={choice.kp:.4g}, ki={choice.ki:.4g} 1/s, λ={choice.lam:.4g}, "
                     f"χ={choice.chi:g}; ITAE {choice.itae:.4g} s², energy {choice.energy:.4g} s")
        plot_control(r.t, r.u, ax=axu, color=chi_color(choice.chi))
        axu.set_ylabel("u")
        axu.set_xlabel("t (s)")
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=120, metadata={"Software": None})
    return buf.getvalue()


def _markdown(report: dict) -> str:
    p, c, s = report["plant"], report["chosen"], report["search"]
    lines = [f"# Tuning report ({report['config'] or 'configuration'})", ""]
    if report["identification"]:
        i = report["identification"]
        lines += [f"Plant identified from `{i['data']}` (delay-free model): "
                  f"K = {i['K']:.4g} ± {i['K_se']:.2g}, T = {i['T']:.4g} ± {i['T_se']:.2g} s, "
                  f"n = {i['n']:.4g} ± {i['n_se']:.2g}, residual RMS {i['rms']:.3g}.", ""]
    else:
        lines += [f"Plant: K = {p['K']:g}, T = {p['T']:g} s, n = {p['n']:g}.", ""]
    sc = report["scenario"]
    lines += [f"Scenario: set-point step {sc['r']:g} at {sc['t_r']:g} s, input disturbance "
              f"{sc['d']:g} at {sc['t_d']:g} s, horizon {sc['t_end']:g} s.", "",
              f"Search: {s['engine']}, population {s['pop']}, {s['gens']} generations, "
              f"{s['seeds']} seed(s) for each χ in {', '.join(f'{x:g}' for x in s['chi'])}; "
              f"objective `{s['objective']}` ({s['method']} simulation). Results in "
              f"`{report['results']}/`.", "",
              "| χ | designs in archive | non-dominated | min " + report["archive"]["columns"][0]
              + " | min " + report["archive"]["columns"][1] + " |", "|---|---|---|---|---|"]
    a, b = report["archive"]["columns"]
    for row in report["per_chi"]:
        lines.append(f"| {row['chi']:g} | {row['n_archive']} | {row['n_front']} | "
                     f"{row['min_' + a]:.6g} | {row['min_' + b]:.6g} |")
    lines += ["", f"Rule: {report['choose']['rule']} ({report['choose']['definition']}).", "",
              f"**Chosen:** kp = {c['kp']:.6g}, ki = {c['ki']:.6g} 1/s, λ = {c['lam']:.6g}, "
              f"χ = {c['chi']:g} (seed {c['seed_index']}): exact ITAE {c['itae']:.6g} s², "
              f"energy {c['energy']:.6g} s, {'stable' if c['stable'] else 'UNSTABLE'}; "
              f"|y(t_end) − r| = {c['final_error']:.3g}.", "",
              "![fronts](fronts.png)", "", "![response](response.png)", "",
              "Export it: `python -m fosp_utils export --report report.json --dt DT "
              "--out controller.json`.", ""]
    return "\n".join(lines)


def write_report(out: str | os.PathLike[str], cfg: TuneConfig, choice: Choice,
                 table: Mapping[str, NDArray], tag: str) -> dict:
    """Write ``report.json``, ``report.md``, ``fronts.png`` and ``response.png`` atomically."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    report = build_report(cfg, choice, table, tag)
    write_atomic(out / "fronts.png", _fronts_figure(cfg, table, choice))
    write_atomic(out / "response.png", _response_figure(cfg, choice))
    write_atomic(out / "report.md", _markdown(report).encode("utf-8"))
    write_atomic(out / "report.json",
                  (json.dumps(report, indent=1, allow_nan=False) + "\n").encode("utf-8"))
    return report


def load_docs(cfg: TuneConfig, out: str | os.PathLike[str]) -> list[dict]:
    """The verified result documents of the configuration's jobs under ``out``."""
    from fosp_utils.store import read_result

    return [read_result(job.path(out)) for job in config_jobs(cfg)]


def tune(cfg: TuneConfig, out: str | os.PathLike[str], *, workers: int = 1,
         executor: object | None = None, progress: bool = False, in_process: bool | None = None,
         retries: int = 2) -> TuneResult:
    """Run (or resume) the sweep of ``cfg`` into ``out``, choose a design and write the report.

    Parameters
    ----------
    cfg : TuneConfig
    out : path
        Output folder: result files under ``out/<tag>/``, ``sweep.log``, and
        the report files.
    workers, executor, progress, in_process, retries
        As :func:`fosp_utils.sweep.run_sweep`.

    Raises
    ------
    RuntimeError
        If some job failed every attempt (its message lists them).
    ValueError
        If no design meets the energy budget, or none is stable.
    """
    from fosp_utils.sweep import run_sweep

    jobs = config_jobs(cfg)
    rep = run_sweep(jobs, out, workers=workers, executor=executor, progress=progress,  # type: ignore[arg-type]
                    in_process=in_process, retries=retries)
    if rep.failures:
        raise RuntimeError(rep.failure_summary())
    docs = load_docs(cfg, out)
    table = pooled_archive(docs)
    choice = choose(cfg, table)
    tag = next(iter(jobs)).tag
    report = write_report(out, cfg, choice, table, tag)
    return TuneResult(choice, report, rep, Path(out))
