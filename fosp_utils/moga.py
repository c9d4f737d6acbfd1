"""Multi-objective GA engines: MATLAB ``gamultiobj`` re-implemented, and DEAP NSGA-II.

The paper (Sec. 4) tunes ``(kp, ki, lam)`` for each predictor order ``chi``
with MATLAB's ``gamultiobj``: population 30, 20 generations, crossover
fraction 0.8, Pareto fraction 0.35, "mutation probability 0.05". This module
reproduces that solver step by step (engine ``"gamultiobj"``) and offers plain
NSGA-II built from DEAP's operators (engine ``"nsga2"``) for comparison.

Both engines minimise an objective given as a batch callable
``f(X) -> F`` with ``X`` of shape ``(m, n_var)`` and ``F`` of shape ``(m, 2)``;
one call evaluates one generation. Rows of ``F`` with any non-finite entry
(an unstable loop: ``evaluate`` returns ``inf`` for both objectives) are set
to ``(inf, inf)``. Such a row is dominated by every finite row, two of them
do not dominate each other, and no arithmetic is ever done on them, so no NaN
can arise in ranking or crowding.

The ``gamultiobj`` engine, generation by generation (MATLAB R2007b-R2019
``stepgamultiobj``, ``trimPopulation``, ``distancecrowding``):

1. ``n_x = round(crossover_fraction * N)`` crossover children and
   ``N - n_x`` mutation children; ``2 n_x + (N - n_x)`` parents are drawn by
   binary tournament on (lower rank, then larger crowding distance; ties keep
   the first player) and shuffled.
2. Crossover is ``crossoverintermediate`` with ratio 1:
   ``child = p1 + u * (p2 - p1)`` with ``u ~ U(0, 1)`` drawn per gene, so the
   child lies in the box spanned by its parents. Crossover children are not
   mutated.
3. Mutation is either ``mutationadaptfeasible`` (default, see
   :func:`mutate_adaptfeasible`) or ``mutationuniform`` with a per-gene rate.
4. Parents and children (2N) are ranked by non-dominated sorting and given
   crowding distances per front, in objective space normalised by
   ``1 + max|f|`` (decision space if the front holds a non-finite objective,
   as MATLAB does).
5. The 2N are trimmed back to N (:func:`trim_population`): front 1 keeps at most
   ``ceil(pareto_fraction * N)`` individuals, front ``i > 1`` a geometric
   share ``ceil(N 0.8**(i-1) (1 - 0.8) / (1 - 0.8**K))``; each front keeps its
   largest crowding distances.

The returned front is the rank-1 part of the final population, about
``ceil(0.35 * 30) = 11`` points, which is what MATLAB returns.

Reading of the paper's "mutation probability 0.05"
----------------------------------------------------
``mutationadaptfeasible``, gamultiobj's default for bound-constrained
problems, has no probability parameter. We read the paper as having used the
defaults, so the default ``mutation="adaptfeasible"`` ignores
``mutation_rate`` (it is still recorded). The other reading, that the authors
set ``MutationFcn = {@mutationuniform, 0.05}``, is ``mutation="uniform"``: each
gene of a mutation child is redrawn uniformly in its bounds with probability
``mutation_rate``. Under that reading most mutation children (0.95**3 = 86%)
are plain copies of their parent.

Random numbers: the ``gamultiobj`` engine draws only from a
:class:`numpy.random.Generator` seeded per run; the ``nsga2`` engine draws
from a private :class:`random.Random` seeded per run, which DEAP's crossover
and mutation operators are made to use for the run's duration (they call
``random.random()`` with no generator argument).
The global :mod:`random` state is never read or seeded, so other threads that
draw from it (a dask worker's event loop) cannot shift a run's stream. Runs in
one process must still not be interleaved (threads), since the operators'
``random`` name is rebound for one run at a time.
"""

from __future__ import annotations

import math
import random
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from deap import base, tools
from deap.tools import crossover as deap_crossover
from deap.tools import mutation as deap_mutation
from numpy.typing import ArrayLike, NDArray

from fosp_utils.ga_operators import (  # re-exported: gamultiobj's operators
    MUTATIONS,
    _spread,
    crossover_intermediate,
    mutate_adaptfeasible,
    mutate_uniform,
    tournament,
)
from fosp_utils.models import LAMBDA_RANGE
from fosp_utils.pareto import (  # re-exported: the engines' ranking lives in pareto.py
    crowding_distance,
    nondominated_mask,
    nondominated_rank,
    sanitize_objectives,
    trim_population,
)

__all__ = [
    "ObjectiveFn",
    "DesignSpace",
    "PAPER_SPACE",
    "LAMBDA_MARGIN",
    "GASettings",
    "PAPER_SETTINGS",
    "ENGINES",
    "MUTATIONS",
    "GenerationStats",
    "MOGAResult",
    "run",
    "sanitize_objectives",
    "nondominated_rank",
    "nondominated_mask",
    "crowding_distance",
    "trim_population",
    "tournament",
    "crossover_intermediate",
    "mutate_adaptfeasible",
    "mutate_uniform",
]

#: Batch objective: ``(m, n_var)`` designs -> ``(m, 2)`` objectives, minimised.
ObjectiveFn = Callable[[NDArray[np.float64]], ArrayLike]

#: Distance kept from the ends of the open interval lam in (0, 2).
LAMBDA_MARGIN: float = 0.01



@dataclass(frozen=True)
class DesignSpace:
    """Names and box bounds of the decision variables.

    Parameters
    ----------
    names : tuple of str
        Variable names, in column order of the design matrix.
    lower, upper : tuple of float
        Finite bounds, ``lower[i] < upper[i]``.

    Notes
    -----
    The default is the paper's search box, ``kp in [0.01, 20]``,
    ``ki in [0.001, 2]`` 1/s and ``lam in [0.01, 1.99]``; see
    :data:`PAPER_SPACE` for why.
    """

    names: tuple[str, ...] = ("kp", "ki", "lam")
    lower: tuple[float, ...] = (0.01, 0.001, LAMBDA_RANGE[0] + LAMBDA_MARGIN)
    upper: tuple[float, ...] = (20.0, 2.0, LAMBDA_RANGE[1] - LAMBDA_MARGIN)

    def __post_init__(self) -> None:
        names = tuple(str(n) for n in self.names)
        lower = tuple(float(v) for v in self.lower)
        upper = tuple(float(v) for v in self.upper)
        if not (len(names) == len(lower) == len(upper)) or not names:
            raise ValueError(
                "bounds: names, lower and upper must be non-empty and of equal length, got "
                f"{len(names)}, {len(lower)}, {len(upper)}"
            )
        if len(set(names)) != len(names):
            raise ValueError(f"bounds: variable names must be unique, got {names}")
        for n, lo, hi in zip(names, lower, upper, strict=True):
            if not (math.isfinite(lo) and math.isfinite(hi)):
                raise ValueError(f"bounds of {n} must be finite, got [{lo!r}, {hi!r}]")
            if not lo < hi:
                raise ValueError(
                    f"bounds of {n} are reversed or empty: lower={lo!r} >= upper={hi!r}; "
                    "need lower < upper"
                )
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "lower", lower)
        object.__setattr__(self, "upper", upper)

    @property
    def n_var(self) -> int:
        """Number of decision variables."""
        return len(self.names)

    @property
    def lo(self) -> NDArray[np.float64]:
        """Lower bounds as an array."""
        return np.asarray(self.lower, dtype=float)

    @property
    def hi(self) -> NDArray[np.float64]:
        """Upper bounds as an array."""
        return np.asarray(self.upper, dtype=float)

    def as_dict(self) -> dict[str, list[float]]:
        """``{name: [lower, upper]}``, for result files."""
        return {
            n: [lo, hi] for n, lo, hi in zip(self.names, self.lower, self.upper, strict=True)
        }


#: The search box of the sweep. The paper gives only lam in (0, 2); we keep
#: 0.01 away from both ends (lam = 0 has no integral action, lam = 2 leaves
#: no phase margin) so that every design is valid for ``Design``. For kp and
#: ki the classical PI tunings of 1/(20 s + 1)**4 (computed in chapter 9:
#: SIMC on the half-rule model gives Kc ~ 0.30, tau_I = 30 s; an ITAE-optimal
#: PI lies near Kp 0.70, Ti 54 s; so ki = Kc/tau_I ~ 0.01 1/s) sit near the
#: low end of the box: the lower
#: bounds, 30x and 10x below them, reach the sluggish low-energy end of the
#: front (the paper's Fig. 7), and the upper bounds, 30x and 200x above them,
#: admit the very aggressive, volatile designs of the paper's Fig. 6; with
#: the predictor, lam + chi <= 2 is stable at any gain, so the box, not
#: stability, limits aggression. The book checks whether fronts press
#: against these bounds.
PAPER_SPACE = DesignSpace()


def _check_int(name: str, value: object, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    if value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def _check_unit(name: str, value: object, *, open_low: bool = False) -> float:
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError) as e:
        raise ValueError(f"{name} must be a number in [0, 1], got {value!r}") from e
    if not (0.0 <= v <= 1.0) or (open_low and v == 0.0):
        lo = "(0" if open_low else "[0"
        raise ValueError(f"{name} must lie in {lo}, 1], got {value!r}")
    return v


@dataclass(frozen=True)
class GASettings:
    """Every hyperparameter of both engines, in one place.

    Parameters
    ----------
    engine : {"gamultiobj", "nsga2"}
        ``"gamultiobj"``: the MATLAB re-implementation; ``"nsga2"``: DEAP's
        ``selNSGA2`` with SBX crossover and polynomial mutation.
    pop_size : int
        Population size N, >= 4 (paper: 30).
    generations : int
        Number of generations after the initial population, >= 0 (paper: 20).
        The budget is ``pop_size * (generations + 1)`` evaluations.
    crossover_fraction : float
        gamultiobj: fraction of children made by crossover (paper: 0.8, its
        "recombination rate").
    pareto_fraction : float
        gamultiobj: cap on front 1 after trimming, as a fraction of N (0.35).
    mutation : {"adaptfeasible", "uniform"}
        gamultiobj mutation operator; see the module notes for the two
        readings of the paper's "mutation probability 0.05".
    mutation_rate : float
        Per-gene probability for ``mutation="uniform"``; unused (but
        recorded) by ``"adaptfeasible"``.
    nsga2_cxpb : float
        nsga2: probability that a pair of selected parents is crossed (0.9,
        as DEAP's example).
    nsga2_eta_crossover, nsga2_eta_mutation : float
        nsga2: distribution indices of SBX and polynomial mutation (20).
    nsga2_indpb : float or None
        nsga2: per-gene mutation probability; ``None`` means ``1 / n_var``.
    """

    engine: str = "gamultiobj"
    pop_size: int = 30
    generations: int = 20
    crossover_fraction: float = 0.8
    pareto_fraction: float = 0.35
    mutation: str = "adaptfeasible"
    mutation_rate: float = 0.05
    nsga2_cxpb: float = 0.9
    nsga2_eta_crossover: float = 20.0
    nsga2_eta_mutation: float = 20.0
    nsga2_indpb: float | None = None

    def __post_init__(self) -> None:
        if self.engine not in ENGINES:
            raise ValueError(f"engine must be one of {sorted(ENGINES)}, got {self.engine!r}")
        if self.mutation not in MUTATIONS:
            raise ValueError(f"mutation must be one of {sorted(MUTATIONS)}, got {self.mutation!r}")
        object.__setattr__(self, "pop_size", _check_int("pop_size", self.pop_size, 4))
        object.__setattr__(self, "generations", _check_int("generations", self.generations, 0))
        for name in ("crossover_fraction", "mutation_rate", "nsga2_cxpb"):
            object.__setattr__(self, name, _check_unit(name, getattr(self, name)))
        object.__setattr__(
            self, "pareto_fraction", _check_unit("pareto_fraction", self.pareto_fraction,
                                                 open_low=True)
        )
        for name in ("nsga2_eta_crossover", "nsga2_eta_mutation"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
            object.__setattr__(self, name, v)
        if self.nsga2_indpb is not None:
            object.__setattr__(
                self, "nsga2_indpb", _check_unit("nsga2_indpb", self.nsga2_indpb)
            )

    @property
    def n_evaluations(self) -> int:
        """Evaluations of one run: ``pop_size * (generations + 1)``."""
        return self.pop_size * (self.generations + 1)

    def as_dict(self) -> dict[str, object]:
        """All fields, for result files."""
        return {f: getattr(self, f) for f in self.__dataclass_fields__}


class GenerationStats(NamedTuple):
    """One line of the logbook."""

    generation: int
    n_evaluations: int
    n_unstable: int
    front1_size: int
    step_size: float
    spread: float


@dataclass(frozen=True)
class MOGAResult:
    """Everything one run produced. Arrays are float64 unless noted.

    Attributes
    ----------
    X_eval, F_eval, gen_eval : ndarray
        Every evaluated design ``(m, n_var)``, its objectives ``(m, 2)`` and
        its generation (int, 0 = initial population), in evaluation order.
    X, F, rank, crowding : ndarray
        Final population, its objectives, non-dominated rank (int, 1 = best)
        and crowding distance (``inf`` at front ends).
    front_X, front_F : ndarray
        The rank-1 part of the final population (what gamultiobj returns).
    archive_X, archive_F : ndarray
        All non-dominated finite points among every evaluation (duplicates
        of a design removed), sorted by the first objective.
    history : tuple of GenerationStats
    """

    X_eval: NDArray[np.float64]
    F_eval: NDArray[np.float64]
    gen_eval: NDArray[np.int64]
    X: NDArray[np.float64]
    F: NDArray[np.float64]
    rank: NDArray[np.int64]
    crowding: NDArray[np.float64]
    front_X: NDArray[np.float64]
    front_F: NDArray[np.float64]
    archive_X: NDArray[np.float64]
    archive_F: NDArray[np.float64]
    history: tuple[GenerationStats, ...] = field(default=())


# ---------------------------------------------------------------------------
# Engines


class _Recorder:
    """Evaluates batches and keeps the evaluation log."""

    def __init__(self, objective: ObjectiveFn) -> None:
        self.objective = objective
        self.X: list[NDArray[np.float64]] = []
        self.F: list[NDArray[np.float64]] = []
        self.gen: list[NDArray[np.int64]] = []

    def __call__(self, X: NDArray[np.float64], generation: int) -> NDArray[np.float64]:
        X = np.ascontiguousarray(X, dtype=float)
        F = sanitize_objectives(self.objective(X.copy()), X.shape[0])
        self.X.append(X)
        self.F.append(F)
        self.gen.append(np.full(X.shape[0], generation, dtype=np.int64))
        return F

    def arrays(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64]]:
        return np.vstack(self.X), np.vstack(self.F), np.concatenate(self.gen)


def _archive(
    X: NDArray[np.float64], F: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    finite = np.isfinite(F).all(axis=1)
    X, F = X[finite], F[finite]
    if len(F) == 0:
        return X, F
    _, first = np.unique(X, axis=0, return_index=True)
    first = np.sort(first)
    X, F = X[first], F[first]
    nd = nondominated_mask(F)
    X, F = X[nd], F[nd]
    order = np.lexsort((F[:, 1], F[:, 0]))
    return X[order], F[order]


def _result(rec: _Recorder, X, F, rank, crowding, history) -> MOGAResult:
    X_eval, F_eval, gen_eval = rec.arrays()
    ax, af = _archive(X_eval, F_eval)
    front = rank == 1
    return MOGAResult(
        X_eval=X_eval, F_eval=F_eval, gen_eval=gen_eval,
        X=X, F=F, rank=rank, crowding=crowding,
        front_X=X[front], front_F=F[front],
        archive_X=ax, archive_F=af, history=tuple(history),
    )


def _gamultiobj_toolbox(
    space: DesignSpace, s: GASettings, rng: np.random.Generator
) -> base.Toolbox:
    lo, hi = space.lo, space.hi
    tb = base.Toolbox()
    tb.register("population", lambda n: lo + (hi - lo) * rng.random((n, space.n_var)))
    tb.register("select", tournament, rng=rng, size=2)
    tb.register("mate", crossover_intermediate, rng=rng)
    if s.mutation == "adaptfeasible":
        tb.register("mutate", lambda X, p, step: mutate_adaptfeasible(X, p, lo, hi, step, rng))
    else:
        tb.register(
            "mutate", lambda X, p, step: mutate_uniform(X, p, lo, hi, s.mutation_rate, rng)
        )
    tb.register("rank", nondominated_rank)
    tb.register("crowding", crowding_distance)
    tb.register("trim", trim_population, n_keep=s.pop_size, pareto_fraction=s.pareto_fraction)
    return tb


def _run_gamultiobj(
    objective: ObjectiveFn, space: DesignSpace, s: GASettings, seed: int
) -> MOGAResult:
    rng = np.random.default_rng(seed)
    tb = _gamultiobj_toolbox(space, s, rng)
    evaluate = _Recorder(objective)
    N = s.pop_size
    n_x = round(s.crossover_fraction * N)
    n_mut = N - n_x

    X = tb.population(N)
    F = evaluate(X, 0)
    rank = tb.rank(F)
    crowd = tb.crowding(X, F, rank)
    spreads = [_spread(crowd, rank, F, F)]
    step = 1.0
    history = [GenerationStats(0, N, int(np.isinf(F[:, 0]).sum()), int((rank == 1).sum()),
                               step, spreads[-1])]
    for g in range(1, s.generations + 1):
        # mutationadaptfeasible's step: 1 for two generations, then x4 if
        # the spread of front 1 grew, /4 if not.
        if g > 2:
            step = min(1.0, step * 4) if spreads[-1] > spreads[-2] else max(
                math.sqrt(np.finfo(float).eps), step / 4)
        parents = tb.select(rank, crowd, 2 * n_x + n_mut)
        parents = parents[rng.permutation(len(parents))]
        kids = np.vstack([tb.mate(X, parents[: 2 * n_x]), tb.mutate(X, parents[2 * n_x:], step)])
        F_kids = evaluate(kids, g)
        X_all = np.vstack([X, kids])
        F_all = np.vstack([F, F_kids])
        rank_all = tb.rank(F_all)
        crowd_all = tb.crowding(X_all, F_all, rank_all)
        keep = tb.trim(rank_all, crowd_all)
        F_old = F
        # The survivors keep the ranks and distances computed on all 2N, as
        # MATLAB does; rank 1 is therefore still mutually non-dominated, while
        # a rank-2 survivor may have lost its dominators to the front-1 cap.
        X, F, crowd = X_all[keep], F_all[keep], crowd_all[keep]
        rank = rank_all[keep]
        spreads.append(_spread(crowd, rank, F, F_old))
        history.append(GenerationStats(g, len(kids), int(np.isinf(F_kids[:, 0]).sum()),
                                       int((rank == 1).sum()), step, spreads[-1]))
    return _result(evaluate, X, F, rank, crowd, history)


class _Fitness(base.Fitness):
    # Defined here rather than with creator.create so that importing or
    # re-running never re-registers global classes.
    weights = (-1.0, -1.0)


class _Individual(list):
    def __init__(self, genes) -> None:
        super().__init__(float(g) for g in genes)
        self.fitness = _Fitness()


def _sel_crowded_tournament(individuals: list, k: int, rnd: random.Random) -> list:
    """Binary tournament on dominance, then crowding distance, for any population size.

    DEAP's ``selTournamentDCD`` needs ``len(individuals)`` divisible by 4 when
    ``k == len(individuals)``, which the paper's N = 30 is not; this draws
    pairs with replacement from the run's own ``rnd`` instead.
    """
    chosen = []
    n = len(individuals)
    for _ in range(k):
        a = individuals[rnd.randrange(n)]
        b = individuals[rnd.randrange(n)]
        if a.fitness.dominates(b.fitness):
            chosen.append(a)
        elif b.fitness.dominates(a.fitness):
            chosen.append(b)
        elif a.fitness.crowding_dist != b.fitness.crowding_dist:
            chosen.append(a if a.fitness.crowding_dist > b.fitness.crowding_dist else b)
        else:
            chosen.append(a if rnd.random() <= 0.5 else b)
    return chosen


def _nsga2_toolbox(space: DesignSpace, s: GASettings, rnd: random.Random) -> base.Toolbox:
    lo, hi = list(space.lower), list(space.upper)
    indpb = s.nsga2_indpb if s.nsga2_indpb is not None else 1.0 / space.n_var
    tb = base.Toolbox()
    tb.register(
        "individual",
        lambda: _Individual(rnd.uniform(a, b) for a, b in zip(lo, hi, strict=True)),
    )
    tb.register("population", lambda n: [tb.individual() for _ in range(n)])
    tb.register("mate", tools.cxSimulatedBinaryBounded, eta=s.nsga2_eta_crossover, low=lo, up=hi)
    tb.register("mutate", tools.mutPolynomialBounded, eta=s.nsga2_eta_mutation, low=lo, up=hi,
                indpb=indpb)
    tb.register("select_parents", _sel_crowded_tournament, rnd=rnd)
    tb.register("select", tools.selNSGA2)
    return tb


def _clone(ind: _Individual) -> _Individual:
    new = _Individual(ind)
    new.fitness.values = ind.fitness.values
    return new


def _run_nsga2(
    objective: ObjectiveFn, space: DesignSpace, s: GASettings, seed: int
) -> MOGAResult:
    # DEAP's operators take no generator: they call `random.random()` through
    # the `random` name of their own modules. Binding that name to a private
    # Random for the run keeps the run's stream to itself, whatever other
    # threads in the process (a dask worker's event loop, say) draw from the
    # global one. Random(seed) gives the stream random.seed(seed) gave before.
    rnd = random.Random(seed)
    with _private_deap_random(rnd):
        return _nsga2_loop(objective, space, s, rnd)


@contextmanager
def _private_deap_random(rnd: random.Random) -> Iterator[None]:
    """Make DEAP's crossover and mutation operators draw from ``rnd`` (not thread-safe
    across runs: one run at a time per process, as the sweep's executors do)."""
    modules = (deap_crossover, deap_mutation)
    saved = [m.random for m in modules]
    for m in modules:
        m.random = rnd
    try:
        yield
    finally:
        for m, r in zip(modules, saved, strict=True):
            m.random = r


def _nsga2_loop(
    objective: ObjectiveFn, space: DesignSpace, s: GASettings, rnd: random.Random
) -> MOGAResult:
    tb = _nsga2_toolbox(space, s, rnd)
    evaluate = _Recorder(objective)
    lo, hi = space.lo, space.hi

    def assign(inds: list, g: int) -> None:
        X = np.array(inds, dtype=float)
        # SBX turns complex for genes outside the bounds; they never are, but
        # a silent complex gene would poison the whole run, so check.
        if not (np.all(X >= lo) and np.all(X <= hi)):
            raise RuntimeError("nsga2 produced a gene outside the bounds")
        for ind, f in zip(inds, evaluate(X, g), strict=True):
            ind.fitness.values = (float(f[0]), float(f[1]))

    pop = tb.population(s.pop_size)
    assign(pop, 0)
    pop = tb.select(pop, s.pop_size)  # assigns crowding distances
    history = [GenerationStats(0, s.pop_size, 0, 0, float("nan"), float("nan"))]
    for g in range(1, s.generations + 1):
        offspring = [_clone(i) for i in tb.select_parents(pop, s.pop_size)]
        for a, b in zip(offspring[::2], offspring[1::2], strict=False):
            if rnd.random() <= s.nsga2_cxpb:
                tb.mate(a, b)
            tb.mutate(a)
            tb.mutate(b)
        if len(offspring) % 2:
            tb.mutate(offspring[-1])
        assign(offspring, g)
        pop = tb.select(pop + offspring, s.pop_size)
        history.append(GenerationStats(g, len(offspring), 0, 0, float("nan"), float("nan")))
    X = np.array(pop, dtype=float)
    F = np.array([i.fitness.values for i in pop], dtype=float)
    rank = nondominated_rank(F)
    crowd = np.array([i.fitness.crowding_dist for i in pop], dtype=float)
    # Fill the per-generation counts from the log rather than tracking them.
    _, F_eval, gen_eval = evaluate.arrays()
    history = [
        h._replace(n_unstable=int(np.isinf(F_eval[gen_eval == h.generation, 0]).sum()))
        for h in history
    ]
    return _result(evaluate, X, F, rank, crowd, history)


#: Engines by name.
ENGINES: dict[str, Callable[..., MOGAResult]] = {
    "gamultiobj": _run_gamultiobj,
    "nsga2": _run_nsga2,
}


#: The paper's settings (Sec. 4) under our default reading.
PAPER_SETTINGS = GASettings()


def run(
    objective: ObjectiveFn,
    space: DesignSpace = PAPER_SPACE,
    settings: GASettings = PAPER_SETTINGS,
    seed: int = 0,
) -> MOGAResult:
    """Run one MO-GA optimisation.

    Parameters
    ----------
    objective : callable
        ``f(X) -> F``: ``X`` of shape ``(m, n_var)`` (a copy; columns in the
        order of ``space.names``), ``F`` of shape ``(m, 2)``, minimised.
        Non-finite rows mean "unstable" and are dominated by every finite row.
    space : DesignSpace
        Bounds of the decision variables.
    settings : GASettings
        Engine and hyperparameters.
    seed : int
        Seeds the run's own generators, >= 0: a numpy Generator for the
        gamultiobj operators, a :class:`random.Random` for the nsga2 (DEAP)
        operators.

    Returns
    -------
    MOGAResult

    Examples
    --------
    >>> import numpy as np
    >>> def schaffer(X):
    ...     return np.column_stack([X[:, 0] ** 2, (X[:, 0] - 2) ** 2])
    >>> res = run(schaffer, DesignSpace(("x",), (-5.0,), (5.0,)), GASettings(generations=10))
    >>> len(res.F_eval), len(res.front_F) <= 11
    (330, True)
    """
    seed = _check_int("seed", seed, 0)
    return ENGINES[settings.engine](objective, space, settings, seed)
