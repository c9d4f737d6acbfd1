"""The study across the class: other plant orders, a scaled scenario, one sweep per plant.

The paper proposes its structure for the class ``K/(Ts+1)**n`` with ``n >= 3``
and studies one member, ``1/(20 s + 1)**4``. The chapter "Across the class"
asks its question for :data:`CLASS_ORDERS` (with ``K = 1`` and ``T = 20`` s).

The scaling rule. The scenario's times are scaled with the plant's mean
residence time ``n T`` (the mean of the impulse response of
``(Ts+1)**-n``): every time of the paper's scenario is multiplied by
``n / 4``, so that for ``n = 4`` it is the paper's set-point step at 5 s, load
at 500 s and horizon 1000 s, and for ``n = 8`` it is 10 s, 1000 s and 2000 s.
Why: the response of any loop around this plant is at best as slow as what
the predictor leaves outside the loop, ``(Ts+1)**-(n - chi)``, and the load
path ``G (1 - Gp2)`` has mean time ``(2n - chi) T``; both grow with ``n``.
With fixed times a slow plant would have its load step arrive before the
set-point response has settled, and a fast plant would spend most of the run
at rest, weighting ITAE differently from the paper. With times proportional
to ``n T`` each plant sees the paper's scenario on its own clock: the load
arrives after 6.25 mean residence times and the run lasts 12.5 of them. The
step sizes (``r = 1``, ``d = 5``) and the grid spacing (1/8 s) are kept; with
``n`` a multiple of 1/2 every event falls on the grid.

The GA's search box, engine, population and generations are the paper's for
every plant, so that only the plant (and its clock) changes.
"""

from __future__ import annotations

from fosp_utils._validate import check_positive
from fosp_utils.models import Plant
from fosp_utils.scenario import PAPER_SCENARIO, Scenario

__all__ = [
    "CLASS_ORDERS",
    "CLASS_CHIS",
    "CLASS_SEEDS",
    "CLASS_T",
    "class_plant",
    "class_scenario",
    "class_folder",
    "sweep_args",
]

#: Plant orders of the study: the paper's n = 4 is studied elsewhere in the book.
CLASS_ORDERS: tuple[float, ...] = (3.0, 4.5, 5.0, 6.0, 8.0)
#: Predictor orders, all in (0, min(2, n)) for every order of the study.
CLASS_CHIS: tuple[float, ...] = (0.4, 0.8, 1.0, 1.2, 1.6)
#: Seeds per (plant, chi); chosen to fit the compute budget (see the chapter).
CLASS_SEEDS: int = 5
#: Time constant of every plant of the study, s.
CLASS_T: float = 20.0
#: The order whose scenario is the paper's.
_REFERENCE_ORDER = 4.0


def class_plant(n: float, *, K: float = 1.0, T: float = CLASS_T) -> Plant:
    """The plant ``K / (T s + 1)**n`` of the study (default ``K = 1``, ``T = 20`` s)."""
    return Plant(K=K, T=T, n=check_positive("n", n))


def class_scenario(n: float, base: Scenario = PAPER_SCENARIO) -> Scenario:
    """The paper's scenario with its times scaled by ``n / 4`` (module notes).

    Parameters
    ----------
    n : float
        Plant order, > 0. With ``n`` a multiple of 1/2 and the paper's grid
        (1/8 s) every step time and the horizon fall on grid points.
    base : Scenario
        The scenario of ``n = 4`` (default the paper's).

    Returns
    -------
    Scenario
        ``t_r``, ``t_d`` and ``t_end`` times ``n / 4``; ``r``, ``d`` and ``dt``
        as in ``base``.

    Raises
    ------
    ValueError
        If ``n`` is not positive, or a scaled time is not a multiple of
        ``base.dt`` (the scenario refuses off-grid events).
    """
    s = check_positive("n", n) / _REFERENCE_ORDER
    return Scenario(t_r=base.t_r * s, r=base.r, t_d=base.t_d * s, d=base.d,
                    t_end=base.t_end * s, dt=base.dt)


def class_folder(n: float) -> str:
    """Sub-folder of the results root for order ``n``: ``class/n3``, ``class/n4.5``."""
    return f"class/n{check_positive('n', n):g}"


def sweep_args(n: float, *, chis: tuple[float, ...] = CLASS_CHIS,
               seeds: int = CLASS_SEEDS) -> list[str]:
    """``python -m fosp_utils sweep`` arguments of order ``n`` (without ``--out``).

    Examples
    --------
    >>> " ".join(sweep_args(8))
    'sweep --plant 1,20,8 --t-r 10 --t-d 1000 --t-end 2000 --chi 0.4 0.8 1 1.2 1.6 --seeds 5'
    """
    p, sc = class_plant(n), class_scenario(n)
    return ["sweep", "--plant", f"{p.K:g},{p.T:g},{p.n:g}",
            "--t-r", f"{sc.t_r:g}", "--t-d", f"{sc.t_d:g}", "--t-end", f"{sc.t_end:g}",
            "--chi", *(f"{c:g}" for c in chis), "--seeds", str(seeds)]
