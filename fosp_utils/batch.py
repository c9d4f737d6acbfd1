"""A population of designs evaluated at once.

A GA evaluates a whole population per generation on one plant, one model and
one scenario. :func:`evaluate_batch` shares with all of them whatever does not
depend on the design (see :mod:`fosp_utils.exact`) and returns, for each
design, the :class:`~fosp_utils.simulate.Evaluation` that
:func:`~fosp_utils.simulate.evaluate` returns for it.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from fosp_utils.exact import CHUNK, ExactSettings, exact_batch, warn_if_inaccurate
from fosp_utils.models import Design, Plant
from fosp_utils.scenario import PAPER_SCENARIO, Scenario
from fosp_utils.simulate import METHODS, Evaluation, evaluate
from fosp_utils.stability import check_stability_batch

__all__ = ["evaluate_batch", "as_designs"]


def as_designs(designs: Sequence[Design] | ArrayLike, model: Plant) -> list[Design]:
    """Validated designs from a sequence of :class:`Design` or an ``(m, 4)`` array.

    Raises
    ------
    ValueError
        Naming the index of the first bad design and its bad parameter.
    """
    if isinstance(designs, np.ndarray) or not all(isinstance(d, Design) for d in designs):
        try:
            X = np.asarray(designs, dtype=float)
        except (TypeError, ValueError) as e:
            raise ValueError(
                "designs must be a sequence of Design or an (m, 4) array of kp, ki, lam, chi"
            ) from e
        if X.ndim != 2 or X.shape[1] != 4:
            raise ValueError(
                f"designs must be an (m, 4) array of kp, ki, lam, chi, got shape {X.shape}"
            )
        rows = [tuple(x) for x in X]
    else:
        rows = [None] * len(designs)
    out = []
    for i, row in enumerate(rows):
        try:
            d = designs[i] if row is None else Design(*row)
            d.check_chi(model)
        except ValueError as e:
            raise ValueError(f"designs[{i}]: {e}") from None
        out.append(d)
    return out


def evaluate_batch(
    designs: Sequence[Design] | ArrayLike,
    plant: Plant | None = None,
    model: Plant | None = None,
    *,
    method: str = "exact",
    scenario: Scenario = PAPER_SCENARIO,
    settings: ExactSettings | None = None,
    approx_settings: object | None = None,
    chunk: int = CHUNK,
) -> list[Evaluation]:
    """Evaluate a population of designs: :func:`~fosp_utils.simulate.evaluate` for each.

    Parameters
    ----------
    designs : sequence of Design, or array_like of shape (m, 4)
        The designs; array rows are ``kp, ki, lam, chi``.
    plant, model, method, scenario, settings, approx_settings
        As in :func:`~fosp_utils.simulate.evaluate`.
    chunk : int
        Designs computed together by the exact engine; bounds its working
        memory (about 2 MB per design at the paper's scenario).

    Returns
    -------
    list of Evaluation
        In the order of ``designs``; each equals ``evaluate`` on that design
        (bit for bit for the exact method). Unstable designs score ``inf``.

    Raises
    ------
    ValueError
        Bad input, naming the design's index and the parameter.
    """
    plant = Plant() if plant is None else plant
    if not isinstance(plant, Plant):
        raise ValueError(f"plant must be a fosp_utils.Plant, got {type(plant).__name__}")
    if model is not None and not isinstance(model, Plant):
        raise ValueError(f"model must be a fosp_utils.Plant or None, got {type(model).__name__}")
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    if not isinstance(scenario, Scenario):
        raise ValueError(f"scenario must be a fosp_utils.scenario.Scenario, got {scenario!r}")
    if settings is not None and not isinstance(settings, ExactSettings):
        raise ValueError(f"settings must be an ExactSettings or None, got {settings!r}")
    if isinstance(chunk, bool) or not isinstance(chunk, int | np.integer) or chunk < 1:
        raise ValueError(f"chunk must be an integer >= 1, got {chunk!r}")
    model = plant if model is None else model
    ds = as_designs(designs, model)
    if method != "exact":
        return [evaluate(d, plant=plant, model=model, method=method, scenario=scenario,
                         settings=settings, approx_settings=approx_settings) for d in ds]
    settings = ExactSettings() if settings is None else settings
    stab = check_stability_batch(ds, plant, model)
    stable = [i for i, st in enumerate(stab) if st.stable]
    # the signals themselves are not returned: only their step metrics
    results = exact_batch([ds[i] for i in stable], plant, model, scenario, settings, chunk,
                          signals=False)
    out = [Evaluation(np.inf, np.inf, False, None, stability=st, deviation_energy=np.inf)
           for st in stab]
    for i, res in zip(stable, results, strict=True):
        warn_if_inaccurate(res.error, f" for designs[{i}]")
        out[i] = Evaluation(res.itae, res.energy, True, res.metrics, res.error, stab[i],
                            res.deviation_energy)
    return out
