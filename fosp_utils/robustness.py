"""One design on many real plants, the predictor keeping the nominal model.

The paper tunes and evaluates on the nominal plant only, although it motivates
the structure by the unknown, possibly non-integer order of real plants. This
module evaluates a design ``(kp, ki, lam, chi)`` whose predictor is built on a
fixed model ``(Km, Tm, nm)`` on a set of perturbed plants ``(K, T, n)``, with
the exact simulator and the exact stability check:

* :func:`plant_grid` builds the perturbed plants (order, gain and time constant
  varied one at a time or jointly);
* :func:`robustness_table` returns, per plant, both objectives, stability and
  the margins of the loop ``L = Gc (G + G3)`` (degrees and factor, NaN where
  there is no crossover), and the objectives relative to the nominal plant.

``tests/robustness_test.py`` checks that on the nominal plant the table equals
the nominal :func:`fosp_utils.simulate.evaluate`, and that for ``chi = nm``
(no predictor) a mismatched plant gives exactly the plain loop on that plant.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from itertools import product

import numpy as np
from numpy.typing import NDArray

from fosp_utils.models import Design, Plant, as_design
from fosp_utils.scenario import PAPER_SCENARIO, Scenario
from fosp_utils.simulate import evaluate

__all__ = ["NOMINAL", "RobustnessTable", "plant_grid", "robustness_table"]

#: The paper's plant ``1/(20 s + 1)**4``, the default nominal model.
NOMINAL = Plant()


def plant_grid(
    nominal: Plant = NOMINAL,
    n: Sequence[float] = (),
    K_factor: Sequence[float] = (1.0,),
    T_factor: Sequence[float] = (1.0,),
) -> list[Plant]:
    """Perturbed plants: every combination of order, gain factor and time-constant factor.

    Parameters
    ----------
    nominal : Plant
        The plant the design was tuned on (default ``1/(20 s + 1)**4``).
    n : sequence of float
        Real orders (any positive reals, non-integer allowed); empty means
        ``(nominal.n,)``.
    K_factor, T_factor : sequence of float
        Multipliers of the nominal gain and time constant (e.g. 0.8, 1.2 for
        +-20 %), > 0 for ``T``, non-zero for ``K``.

    Returns
    -------
    list of Plant
        In the order of ``itertools.product(n, K_factor, T_factor)``.
    """
    orders = tuple(n) if len(n) else (nominal.n,)
    return [Plant(K=nominal.K * kf, T=nominal.T * tf, n=nn)
            for nn, kf, tf in product(orders, K_factor, T_factor)]


@dataclass(frozen=True)
class RobustnessTable:
    """Objectives and margins of one design on each plant of a list.

    Attributes
    ----------
    plants : tuple of Plant
    itae, energy : ndarray
        ITAE (s^2) and control energy (s) on each plant; ``inf`` if unstable.
    stable : ndarray of bool
    phase_margin_deg : ndarray
        Phase margin of ``L = Gc (G + G3)`` in degrees (NaN: no gain crossover).
    gain_margin : ndarray
        Gain margin as a factor (NaN: no phase crossover of -180 degrees).
    itae_ratio, energy_ratio : ndarray
        ``itae / itae_nominal`` and ``energy / energy_nominal``, nominal being
        the design on its own model.
    nominal_itae, nominal_energy : float
    """

    plants: tuple[Plant, ...]
    itae: NDArray[np.float64]
    energy: NDArray[np.float64]
    stable: NDArray[np.bool_]
    phase_margin_deg: NDArray[np.float64]
    gain_margin: NDArray[np.float64]
    itae_ratio: NDArray[np.float64]
    energy_ratio: NDArray[np.float64]
    nominal_itae: float
    nominal_energy: float

    def column(self, name: str) -> NDArray[np.float64]:
        """Plant parameter ``"K"``, ``"T"`` or ``"n"`` of every row."""
        if name not in ("K", "T", "n"):
            raise ValueError(f"name must be 'K', 'T' or 'n', got {name!r}")
        return np.array([getattr(p, name) for p in self.plants])


def robustness_table(
    design: Design | float | None = None,
    *args: float | Iterable[Plant] | Plant,
    plants: Iterable[Plant] | None = None,
    model: Plant | None = None,
    scenario: Scenario = PAPER_SCENARIO,
    **numbers: float,
) -> RobustnessTable:
    """Evaluate one design on each plant, the predictor built on ``model``.

    Called as ``robustness_table(design, plants, model=..., scenario=...)`` or
    with ``kp, ki, lam, chi`` in place of the design.

    Parameters
    ----------
    design : Design
        The design (``ki`` in 1/s, ``0 < lam < 2``, ``0 < chi <= model.n``),
        or ``kp`` followed by ``ki, lam, chi``.
    plants : iterable of Plant
        Real plants, e.g. from :func:`plant_grid`.
    model : Plant, optional
        The predictor's (nominal) model; default ``1/(20 s + 1)**4``.
    scenario : Scenario

    Returns
    -------
    RobustnessTable
    """
    design, rest = as_design("robustness_table", design, args, 2, numbers)
    for name, value in zip(("plants", "model"), rest, strict=False):
        if {"plants": plants, "model": model}[name] is not None:
            raise ValueError(f"robustness_table got {name} both by position and by keyword")
        if name == "plants":
            plants = value
        else:
            model = value
    model = NOMINAL if model is None else model
    if plants is None:
        raise ValueError("plants must be given: an iterable of Plant, e.g. from plant_grid()")
    plants = tuple(plants)
    if not all(isinstance(p, Plant) for p in plants):
        raise ValueError("plants must hold fosp_utils.Plant objects only")
    if not plants:
        raise ValueError("plants must hold at least one Plant")
    if not isinstance(model, Plant):
        raise ValueError(f"model must be a fosp_utils.Plant, got {type(model).__name__}")
    nom = evaluate(design, plant=model, scenario=scenario)
    rows = []
    for p in plants:
        ev = evaluate(design, plant=p, model=model, scenario=scenario)
        st = ev.stability  # decided once, inside evaluate
        rows.append((ev.itae, ev.energy, ev.stable, st.phase_margin_deg, st.gain_margin))
    itae, energy, stable, pm, gm = (np.array(c) for c in zip(*rows, strict=True))
    itae, energy = itae.astype(float), energy.astype(float)
    # A design unstable on its own model has no finite reference: ratios are NaN.
    with np.errstate(invalid="ignore"):
        itae_ratio, energy_ratio = itae / nom.itae, energy / nom.energy
    return RobustnessTable(
        plants, itae, energy, stable.astype(bool), pm.astype(float), gm.astype(float),
        itae_ratio, energy_ratio, float(nom.itae), float(nom.energy),
    )
