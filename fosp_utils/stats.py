"""Statistics over seeds of the chi sweep: hypervolume, rank tests, effect sizes, attainment.

One run is one ``(chi, seed)`` job; its front is a set of ``(ITAE, energy)``
points (the final rank-1 set by default, or the archive). To compare chi
values fairly every front is measured with one normalisation and one
reference point, fixed from the pooled data of *all* chi values:

* **whole front**: objectives optionally ``log10``-transformed (they span
  decades, paper Fig. 5), then scaled to ``[0, 1]`` between the pooled ideal
  (minimum) and nadir (maximum) of the finite points; reference point
  ``1 + margin`` (1.1) in each scaled objective. The hypervolume is a
  fraction of the box ``[0, 1.1]**2``.
* **reasonable region** (the paper's dotted box of Fig. 5/8): the box
  ``[ideal, corner]`` in linear units, with ``corner`` a pooled quantile of
  each objective (:func:`reasonable_box`); the hypervolume uses ``corner``
  as reference point and is a fraction of the box, so only the part of a
  front inside the box counts.

Then per chi over seeds: Kruskal-Wallis; pairwise two-sided Mann-Whitney U
with Holm's step-down correction; Vargha-Delaney ``A12``; median
(50%) attainment surfaces (:func:`moocore.eaf`); and a summary table.
Unstable points (non-finite objectives) never enter a front.

Each run stores two sets: the returned rank-1 set, which MATLAB's Pareto
fraction trims differently for each chi, and the archive of every
non-dominated design the run evaluated. :func:`trim_table` summarises, per
chi, what the trim removed. :func:`matched_energy` states differences in
engineering units: per seed, the smallest ITAE within each energy budget
(:func:`best_itae_at_energy`), its median over seeds in per cent against a
reference chi, and a seeded bootstrap interval over seeds.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import moocore
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import stats as sps

__all__ = [
    "RunFront",
    "Normalisation",
    "Box",
    "HypervolumeTable",
    "PairwiseTest",
    "fronts_from_results",
    "finite_points",
    "hypervolume",
    "normalisation_from",
    "reasonable_box",
    "hypervolume_table",
    "holm",
    "a12",
    "kruskal",
    "pairwise_mannwhitney",
    "attainment_surfaces",
    "summary_table",
    "format_summary",
    "points_in_box",
    "trim_table",
    "best_itae_at_energy",
    "MatchedEnergy",
    "matched_energy",
]


class RunFront(NamedTuple):
    """The front of one run: ``F`` of shape ``(k, 2)``, minimised."""

    chi: float
    seed_index: int
    F: NDArray[np.float64]


def fronts_from_results(docs: Iterable[Mapping], which: str = "front") -> list[RunFront]:
    """Fronts of result documents read by :func:`fosp_utils.store.read_result`.

    Parameters
    ----------
    docs : iterable of dict
    which : {"front", "archive"}
        The final rank-1 set (what gamultiobj returns) or every
        non-dominated point evaluated.
    """
    if which not in ("front", "archive"):
        raise ValueError(f"which must be 'front' or 'archive', got {which!r}")
    out = []
    for d in docs:
        t = d[which]
        F = np.column_stack([np.asarray(t["itae"], float), np.asarray(t["energy"], float)])
        out.append(RunFront(float(d["config"]["chi"]), int(d["config"]["seed_index"]), F))
    return out


def finite_points(F: ArrayLike) -> NDArray[np.float64]:
    """Rows of ``F`` (shape ``(k, 2)``) with both objectives finite."""
    F = np.asarray(F, dtype=float).reshape(-1, 2)
    return F[np.isfinite(F).all(axis=1)]


@dataclass(frozen=True)
class Normalisation:
    """Map ``f -> (t(f) - lo) / (hi - lo)``, ``t = log10`` if ``log`` else identity.

    ``lo`` and ``hi`` are in transformed units.
    """

    lo: tuple[float, float]
    hi: tuple[float, float]
    log: bool = False

    def __post_init__(self) -> None:
        lo, hi = np.asarray(self.lo, float), np.asarray(self.hi, float)
        if lo.shape != (2,) or hi.shape != (2,) or not np.isfinite([lo, hi]).all():
            raise ValueError(f"lo and hi must be two finite numbers each, got {self.lo}, {self.hi}")
        if not (hi > lo).all():
            raise ValueError(f"need hi > lo in both objectives, got lo={self.lo}, hi={self.hi}")
        object.__setattr__(self, "lo", tuple(float(v) for v in lo))
        object.__setattr__(self, "hi", tuple(float(v) for v in hi))

    def apply(self, F: ArrayLike) -> NDArray[np.float64]:
        """Normalised copy of the finite rows of ``F``."""
        F = finite_points(F)
        if self.log:
            if (F <= 0).any():
                raise ValueError("log normalisation needs positive objectives")
            F = np.log10(F)
        return (F - np.asarray(self.lo)) / (np.asarray(self.hi) - np.asarray(self.lo))


def normalisation_from(fronts: Iterable[ArrayLike], *, log: bool = False) -> Normalisation:
    """Pooled ideal and nadir of all finite points of ``fronts``.

    Raises
    ------
    ValueError
        If there are no finite points or an objective is constant.
    """
    pts = [finite_points(F) for F in fronts]
    P = np.vstack(pts) if pts else np.empty((0, 2))
    if len(P) == 0:
        raise ValueError("fronts: no finite points to normalise with")
    if log:
        if (P <= 0).any():
            raise ValueError("log normalisation needs positive objectives")
        P = np.log10(P)
    return Normalisation(tuple(P.min(axis=0)), tuple(P.max(axis=0)), log)


def hypervolume(F: ArrayLike, ref: ArrayLike, norm: Normalisation | None = None) -> float:
    """Hypervolume (minimisation) of the finite rows of ``F`` w.r.t. ``ref``.

    ``ref`` is in normalised units if ``norm`` is given. Points that do not
    strictly dominate ``ref`` contribute nothing; an empty front gives 0.

    Examples
    --------
    >>> hypervolume([[0.0, 1.0], [1.0, 0.0]], [2.0, 2.0])
    3.0
    """
    P = finite_points(F) if norm is None else norm.apply(F)
    if len(P) == 0:
        return 0.0
    return float(moocore.hypervolume(P, ref=np.asarray(ref, dtype=float)))


@dataclass(frozen=True)
class Box:
    """The "reasonable region" ``[ideal, corner]`` in objective units (ITAE s^2, energy s)."""

    ideal: tuple[float, float]
    corner: tuple[float, float]

    def __post_init__(self) -> None:
        lo, hi = np.asarray(self.ideal, float), np.asarray(self.corner, float)
        if lo.shape != (2,) or hi.shape != (2,) or not np.isfinite([lo, hi]).all():
            raise ValueError(f"box: ideal and corner must be two finite numbers each, got "
                             f"{self.ideal}, {self.corner}")
        if not (hi > lo).all():
            raise ValueError(f"box: need corner > ideal, got {self.ideal}, {self.corner}")
        object.__setattr__(self, "ideal", tuple(float(v) for v in lo))
        object.__setattr__(self, "corner", tuple(float(v) for v in hi))

    def hypervolume(self, F: ArrayLike) -> float:
        """Fraction of the box dominated by ``F`` (in [0, 1])."""
        norm = Normalisation(self.ideal, self.corner, log=False)
        return hypervolume(F, (1.0, 1.0), norm)


def reasonable_box(fronts: Iterable[ArrayLike], quantile: float = 0.75) -> Box:
    """Box from the pooled finite front points of all runs and all chi.

    ``ideal`` is the pooled minimum of each objective and ``corner`` its
    ``quantile`` (default 0.75) over the pooled points: the box drops the
    extreme ITAE and extreme energy tails the paper calls unreasonable
    (Figs. 6-7) while keeping the trade-off between them.
    """
    if not 0.0 < quantile <= 1.0:
        raise ValueError(f"quantile must lie in (0, 1], got {quantile!r}")
    pts = [finite_points(F) for F in fronts]
    P = np.vstack(pts) if pts else np.empty((0, 2))
    if len(P) == 0:
        raise ValueError("fronts: no finite points to define a box with")
    return Box(tuple(P.min(axis=0)), tuple(np.quantile(P, quantile, axis=0)))


@dataclass(frozen=True)
class HypervolumeTable:
    """Hypervolumes of every run, with the shared normalisation and box.

    Attributes
    ----------
    chi, seed_index : ndarray
        Run identity.
    hv : ndarray
        Whole-front hypervolume (normalised, reference ``1 + margin``).
    hv_box : ndarray
        Fraction of the reasonable-region box dominated.
    norm : Normalisation
    ref : tuple of float
        Reference point in normalised units.
    box : Box
    """

    chi: NDArray[np.float64]
    seed_index: NDArray[np.int64]
    hv: NDArray[np.float64]
    hv_box: NDArray[np.float64]
    norm: Normalisation
    ref: tuple[float, float]
    box: Box

    def by_chi(self, which: str = "hv") -> dict[float, NDArray[np.float64]]:
        """``{chi: values over seeds}`` of ``"hv"`` or ``"hv_box"``."""
        values = getattr(self, which)
        return {float(c): values[self.chi == c] for c in np.unique(self.chi)}


def hypervolume_table(
    runs: Sequence[RunFront],
    *,
    log: bool = True,
    margin: float = 0.1,
    norm: Normalisation | None = None,
    box: Box | None = None,
) -> HypervolumeTable:
    """Hypervolume per run, with one normalisation, reference point and box for all chi.

    Parameters
    ----------
    runs : sequence of RunFront
    log : bool
        Normalise ``log10`` of the objectives (default) for the whole-front
        hypervolume; ignored if ``norm`` is given.
    margin : float
        Reference point ``1 + margin`` in normalised units, > 0.
    norm, box : optional
        Fix them explicitly (e.g. to compare engines on the same scale);
        default from the pooled runs (:func:`normalisation_from`,
        :func:`reasonable_box`).
    """
    if not margin > 0:
        raise ValueError(f"margin must be > 0, got {margin!r}")
    if not runs:
        raise ValueError("runs: give at least one run")
    norm = norm or normalisation_from([r.F for r in runs], log=log)
    box = box or reasonable_box([r.F for r in runs])
    ref = (1.0 + margin, 1.0 + margin)
    return HypervolumeTable(
        chi=np.array([r.chi for r in runs], dtype=float),
        seed_index=np.array([r.seed_index for r in runs], dtype=np.int64),
        hv=np.array([hypervolume(r.F, ref, norm) for r in runs]),
        hv_box=np.array([box.hypervolume(r.F) for r in runs]),
        norm=norm, ref=ref, box=box,
    )


def holm(p: ArrayLike) -> NDArray[np.float64]:
    """Holm step-down adjusted p-values (family-wise error control).

    ``p_adj[(i)] = max_{j <= i} min(1, (m - j + 1) p[(j)])`` over the
    ascending order ``(1) ... (m)``, returned in the input order.

    Examples
    --------
    >>> holm([0.01, 0.04, 0.03, 0.005]).tolist()
    [0.03, 0.06, 0.06, 0.02]
    """
    p = np.asarray(p, dtype=float)
    if p.ndim != 1 or ((p < 0) | (p > 1) | ~np.isfinite(p)).any():
        raise ValueError("p must be a 1-d array of probabilities in [0, 1]")
    m = len(p)
    order = np.argsort(p, kind="stable")
    adj = np.minimum(1.0, np.maximum.accumulate((m - np.arange(m)) * p[order]))
    out = np.empty(m)
    out[order] = adj
    return out


def a12(x: ArrayLike, y: ArrayLike) -> float:
    """Vargha-Delaney ``A12 = P(X > Y) + P(X = Y) / 2`` from two samples.

    0.5 means no effect; 1 means every ``x`` exceeds every ``y``. With
    hypervolume (larger is better), ``A12 > 0.5`` favours ``x``.
    """
    x, y = np.asarray(x, float).ravel(), np.asarray(y, float).ravel()
    if x.size == 0 or y.size == 0:
        raise ValueError("a12 needs two non-empty samples")
    gt = (x[:, None] > y[None, :]).sum()
    eq = (x[:, None] == y[None, :]).sum()
    return float((gt + 0.5 * eq) / (x.size * y.size))


def kruskal(groups: Mapping[float, ArrayLike]) -> tuple[float, float]:
    """Kruskal-Wallis H test over the groups; returns ``(H, p)``.

    If every value is identical the test is undefined; ``(0.0, 1.0)`` is
    returned (no evidence of a difference).
    """
    samples = [np.asarray(v, float) for v in groups.values()]
    if len(samples) < 2 or any(s.size == 0 for s in samples):
        raise ValueError("kruskal needs at least two non-empty groups")
    pooled = np.concatenate(samples)
    if np.all(pooled == pooled[0]):
        return 0.0, 1.0
    res = sps.kruskal(*samples)
    return float(res.statistic), float(res.pvalue)


class PairwiseTest(NamedTuple):
    """One pair of chi values: U statistic, raw and Holm-adjusted p, and A12(a, b)."""

    chi_a: float
    chi_b: float
    U: float
    p: float
    p_holm: float
    a12: float


def pairwise_mannwhitney(groups: Mapping[float, ArrayLike]) -> list[PairwiseTest]:
    """Two-sided Mann-Whitney U for every pair of groups, Holm-corrected over all pairs."""
    keys = sorted(groups)
    if len(keys) < 2:
        raise ValueError("pairwise tests need at least two groups")
    rows = []
    for a, b in itertools.combinations(keys, 2):
        x, y = np.asarray(groups[a], float), np.asarray(groups[b], float)
        if np.all(np.concatenate([x, y]) == x[0]):
            U, p = 0.5 * x.size * y.size, 1.0  # identical samples: no evidence
        else:
            r = sps.mannwhitneyu(x, y, alternative="two-sided")
            U, p = float(r.statistic), float(r.pvalue)
        rows.append((a, b, U, p, a12(x, y)))
    adj = holm([r[3] for r in rows])
    return [PairwiseTest(a, b, U, p, float(q), e) for (a, b, U, p, e), q in zip(rows, adj,
                                                                                strict=True)]


def attainment_surfaces(
    runs: Sequence[RunFront], percentile: float = 50.0
) -> dict[float, NDArray[np.float64]]:
    """``percentile`` attainment surface of each chi over its seeds (:func:`moocore.eaf`).

    Returns
    -------
    dict
        ``{chi: (k, 2) array}`` of the surface's points sorted by the first
        objective, in objective units.

    Raises
    ------
    ValueError
        If a run has no finite point: the EAF would silently count one run fewer.
    """
    out: dict[float, NDArray[np.float64]] = {}
    for chi in sorted({r.chi for r in runs}):
        pts, sets = [], []
        for k, r in enumerate(r for r in runs if r.chi == chi):
            P = finite_points(r.F)
            if len(P) == 0:
                raise ValueError(f"run chi={chi}, seed {r.seed_index} has no finite point")
            pts.append(P)
            sets.append(np.full(len(P), k + 1))
        eaf = moocore.eaf(np.vstack(pts), np.concatenate(sets), percentiles=[percentile])
        surf = np.asarray(eaf)[:, :2]
        out[chi] = surf[np.argsort(surf[:, 0], kind="stable")]
    return out


def summary_table(table: HypervolumeTable, which: str = "hv") -> list[dict[str, float]]:
    """Rows ``{chi, n, median, q1, q3, iqr, rank}`` per chi; rank 1 = largest median."""
    groups = table.by_chi(which)
    rows = []
    for chi, v in groups.items():
        q1, med, q3 = np.quantile(v, [0.25, 0.5, 0.75])
        rows.append({"chi": chi, "n": int(v.size), "median": float(med), "q1": float(q1),
                     "q3": float(q3), "iqr": float(q3 - q1)})
    meds = np.array([r["median"] for r in rows])
    ranks = sps.rankdata(-meds, method="min")
    for r, k in zip(rows, ranks, strict=True):
        r["rank"] = int(k)
    return rows


def format_summary(rows: Sequence[Mapping[str, float]]) -> str:
    """Plain-text table of :func:`summary_table` rows."""
    lines = [f"{'chi':>5} {'n':>3} {'median HV':>10} {'IQR':>8} {'rank':>4}"]
    for r in rows:
        lines.append(f"{r['chi']:5.2f} {r['n']:3d} {r['median']:10.4f} {r['iqr']:8.4f} "
                     f"{r['rank']:4d}")
    return "\n".join(lines)


# --------------------------------------------------------------------------- the two sets of a run


def points_in_box(F: ArrayLike, box: Box) -> int:
    """Number of finite rows of ``F`` inside ``box`` (closed): the points its hypervolume sees."""
    P = finite_points(F)
    lo, hi = np.asarray(box.ideal), np.asarray(box.corner)
    return int(np.count_nonzero(((P >= lo) & (P <= hi)).all(axis=1)))


def trim_table(
    fronts: Sequence[RunFront],
    archives: Sequence[RunFront],
    hv_front: Mapping[str, ArrayLike],
    hv_archive: Mapping[str, ArrayLike],
    boxes: Mapping[str, Box] | None = None,
) -> list[dict[str, float]]:
    """How the returned set of each run differs from its archive, summarised per chi.

    Parameters
    ----------
    fronts, archives : sequence of RunFront
        The returned rank-1 set and the archive of the same runs, in the same
        order (checked by ``(chi, seed_index)``).
    hv_front, hv_archive : mapping of region name to array
        Hypervolume of every run in that region, in run order (e.g.
        ``HypervolumeTable.hv_box``), with one normalisation for both sets.
    boxes : mapping of region name to Box, optional
        Regions in which to count points.

    Returns
    -------
    list of dict
        One row per chi, medians over its runs: ``points_front``,
        ``points_archive`` (finite points), ``reach_front``,
        ``reach_archive`` (largest energy J2 of the set), ``in_<box>_front``
        and ``in_<box>_archive`` (points inside each box), ``share_<region>``
        (median over runs of the front's hypervolume over the archive's, NaN
        where the archive's is 0) and ``iqr_<region>_front`` /
        ``iqr_<region>_archive`` (interquartile range of the hypervolume
        over seeds: the seed-to-seed spread on each set).
    """
    if len(fronts) != len(archives) or any(
            (a.chi, a.seed_index) != (b.chi, b.seed_index)
            for a, b in zip(fronts, archives, strict=True)):
        raise ValueError("fronts and archives must list the same runs in the same order")
    if set(hv_front) != set(hv_archive):
        raise ValueError("hv_front and hv_archive must name the same regions")
    boxes = dict(boxes or {})
    chi = np.array([r.chi for r in fronts])
    hf = {k: np.asarray(v, float) for k, v in hv_front.items()}
    ha = {k: np.asarray(v, float) for k, v in hv_archive.items()}
    for k in hf:
        if hf[k].shape != (len(fronts),) or ha[k].shape != (len(fronts),):
            raise ValueError(f"region {k!r}: need one hypervolume per run ({len(fronts)})")

    def reach(F: ArrayLike) -> float:
        P = finite_points(F)
        return float(P[:, 1].max()) if len(P) else float("nan")

    rows = []
    for c in sorted(set(chi.tolist())):
        m = chi == c
        fr = [r for r, k in zip(fronts, m, strict=True) if k]
        ar = [r for r, k in zip(archives, m, strict=True) if k]
        row: dict[str, float] = {
            "chi": float(c), "runs": int(m.sum()),
            "points_front": float(np.median([len(finite_points(r.F)) for r in fr])),
            "points_archive": float(np.median([len(finite_points(r.F)) for r in ar])),
            "reach_front": float(np.median([reach(r.F) for r in fr])),
            "reach_archive": float(np.median([reach(r.F) for r in ar])),
        }
        for name, box in boxes.items():
            row[f"in_{name}_front"] = float(np.median([points_in_box(r.F, box) for r in fr]))
            row[f"in_{name}_archive"] = float(np.median([points_in_box(r.F, box) for r in ar]))
        for name in hf:
            a, f = ha[name][m], hf[name][m]
            with np.errstate(invalid="ignore", divide="ignore"):
                share = np.where(a > 0, f / np.where(a > 0, a, 1.0), np.nan)
            row[f"share_{name}"] = float(np.nanmedian(share)) if np.isfinite(share).any() \
                else float("nan")
            for tag, v in (("front", f), ("archive", a)):
                q1, q3 = np.quantile(v, [0.25, 0.75])
                row[f"iqr_{name}_{tag}"] = float(q3 - q1)
        rows.append(row)
    return rows


# --------------------------------------------------------------------------- matched energy


def best_itae_at_energy(F: ArrayLike, budgets: ArrayLike) -> NDArray[np.float64]:
    """Smallest ITAE among the points of ``F`` whose energy is at most each budget.

    Parameters
    ----------
    F : array_like, shape (k, 2)
        ``(ITAE, energy)`` rows; non-finite rows are ignored.
    budgets : array_like
        Energy budgets (J2 units, s times input units squared).

    Returns
    -------
    ndarray
        One value per budget; ``inf`` where no point fits the budget.

    Examples
    --------
    >>> best_itae_at_energy([[3.0, 1.0], [1.0, 5.0]], [0.5, 1.0, 4.0, 9.0]).tolist()
    [inf, 3.0, 3.0, 1.0]
    """
    P = finite_points(F)
    b = np.asarray(budgets, dtype=float)
    if b.ndim != 1 or not np.isfinite(b).all():
        raise ValueError("budgets must be a 1-d array of finite energies")
    if len(P) == 0:
        return np.full(b.shape, np.inf)
    order = np.argsort(P[:, 1], kind="stable")
    e, best = P[order, 1], np.minimum.accumulate(P[order, 0])
    k = np.searchsorted(e, b, side="right")  # points with energy <= budget
    return np.where(k > 0, best[np.maximum(k - 1, 0)], np.inf)


@dataclass(frozen=True)
class MatchedEnergy:
    """Smallest ITAE each chi reaches within each energy budget, over seeds.

    Attributes
    ----------
    budgets : ndarray
        Energy budgets, increasing.
    best : dict
        ``{chi: (seeds, budgets) array}`` of each run's smallest ITAE.
    median : dict
        ``{chi: (budgets,) array}``, the median over seeds.
    gap : dict
        ``{chi: (budgets,) array}``: ``100 (median_chi / median_ref - 1)``,
        percent ITAE against ``reference`` at the same energy (negative: chi
        reaches a smaller ITAE).
    lo, hi : dict
        Percentile bootstrap interval of ``gap`` over seeds (the seeds of
        chi and of the reference resampled independently; zero for the
        reference itself).
    reference : float
    level : float
    """

    budgets: NDArray[np.float64]
    best: dict[float, NDArray[np.float64]]
    median: dict[float, NDArray[np.float64]]
    gap: dict[float, NDArray[np.float64]]
    lo: dict[float, NDArray[np.float64]]
    hi: dict[float, NDArray[np.float64]]
    reference: float
    level: float


def matched_energy(
    runs: Sequence[RunFront],
    budgets: ArrayLike,
    *,
    reference: float = 1.0,
    n_boot: int = 2000,
    level: float = 0.95,
    seed: int = 0,
) -> MatchedEnergy:
    """Compare chi at matched energy: per seed, the smallest ITAE within each budget.

    Parameters
    ----------
    runs : sequence of RunFront
        Usually the archives (every non-dominated design a run evaluated).
    budgets : array_like
        Energy budgets; every run should reach each of them (else its value
        is ``inf`` and a median may be ``inf``).
    reference : float
        The chi the gaps are taken against (default 1, the integer order).
    n_boot : int
        Bootstrap resamples of the seeds, >= 100.
    level : float
        Coverage of the interval, in (0, 1).
    seed : int
        Seed of the bootstrap's generator (results are reproducible).

    Returns
    -------
    MatchedEnergy
    """
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must lie in (0, 1), got {level!r}")
    if n_boot < 100:
        raise ValueError(f"n_boot must be >= 100, got {n_boot!r}")
    b = np.sort(np.asarray(budgets, dtype=float))
    chis = sorted({r.chi for r in runs})
    if reference not in chis:
        raise ValueError(f"reference chi {reference!r} is not among the runs' chi {chis}")
    best = {c: np.array([best_itae_at_energy(r.F, b) for r in runs if r.chi == c]) for c in chis}
    median = {c: np.median(v, axis=0) for c, v in best.items()}
    rng = np.random.default_rng(seed)
    ref = best[reference]
    ref_boot = np.median(ref[rng.integers(0, len(ref), (n_boot, len(ref)))], axis=1)
    gap, lo, hi = {}, {}, {}
    q = [50 * (1 - level), 50 * (1 + level)]
    with np.errstate(invalid="ignore", divide="ignore"):
        for c in chis:
            v = best[c]
            boot = np.median(v[rng.integers(0, len(v), (n_boot, len(v)))], axis=1)
            g = 100.0 * (boot / ref_boot - 1.0)
            gap[c] = 100.0 * (median[c] / median[reference] - 1.0)
            lo[c], hi[c] = np.percentile(g, q, axis=0)
    # The reference against itself is 0 by definition, not an estimate.
    lo[reference] = hi[reference] = np.zeros_like(b)
    return MatchedEnergy(b, best, median, gap, lo, hi, float(reference), float(level))
