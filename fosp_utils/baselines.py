"""Standard designs a practitioner would compare against, on the paper's scenario.

Three families, all integer-order (``lam = 1``):

* PI tuned by rule from a first-order-plus-dead-time (FOPDT) model
  ``K e^{-theta s} / (tau s + 1)`` obtained by Skogestad's half rule:
  SIMC (:func:`simc_pi`) and AMIGO (:func:`amigo_pi`). Without a predictor
  such a PI on the plant ``K/(Ts+1)**n`` is exactly the package's loop with
  ``lam = 1`` and ``chi = n`` (``G3 = 0``), so it is evaluated with the exact
  simulator :func:`fosp_utils.simulate.evaluate`.
* PI with a *classical* Smith predictor built on the FOPDT model
  (:func:`simulate_smith`, :func:`smith_stability`). The predictor feeds back
  ``Gm0 (1 - e^{-theta s}) u`` with ``Gm0 = Km/(tau s + 1)``.
* Batch objectives for the MO-GA of :mod:`fosp_utils.moga` over ``(kp, ki)``
  with a fixed controller order and predictor (:func:`fixed_order_objective`,
  :func:`smith_objective`).

The tuning rules live in :mod:`fosp_utils.pi_tuning`, the Smith-predictor loop
in :mod:`fosp_utils.smith`; this module gathers them under one name.
"""

from __future__ import annotations

from fosp_utils.pi_tuning import (
    FOPDT,
    PIGains,
    amigo_pi,
    fixed_order_objective,
    half_rule,
    simc_pi,
)
from fosp_utils.smith import SmithResponse, simulate_smith, smith_objective, smith_stability

__all__ = [
    "FOPDT",
    "PIGains",
    "SmithResponse",
    "half_rule",
    "simc_pi",
    "amigo_pi",
    "simulate_smith",
    "smith_stability",
    "smith_objective",
    "fixed_order_objective",
]
