"""PI tuning rules from a first-order-plus-dead-time model of ``K/(Ts+1)**n``.

* :func:`half_rule`: Skogestad's half rule, ``K/(Ts+1)**n`` to the FOPDT model
  ``K e^{-theta s} / (tau s + 1)``;
* :func:`simc_pi` (SIMC) and :func:`amigo_pi` (AMIGO): PI gains from that model;
* :func:`fixed_order_objective`: the MO-GA objective over ``(kp, ki)`` of the
  exact loop at a fixed controller order and predictor.

Without a predictor such a PI on the plant ``K/(Ts+1)**n`` is exactly the
package's loop with ``lam = 1`` and ``chi = n`` (``G3 = 0``), so it is
evaluated with the exact simulator :func:`fosp_utils.simulate.evaluate`.

References
----------
S. Skogestad, "Simple analytic rules for model reduction and PID controller
tuning", J. Process Control 13 (2003) 291-309 (half rule, SIMC).
K. J. Astrom, T. Hagglund, "Revisiting the Ziegler-Nichols step response
method for PID control", J. Process Control 14 (2004) 635-650 (AMIGO);
*Advanced PID Control*, ISA, 2006, Sec. 7.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fosp_utils._validate import check_positive, check_real
from fosp_utils.models import Plant
from fosp_utils.scenario import PAPER_SCENARIO, Scenario
from fosp_utils.simulate import evaluate

__all__ = ["FOPDT", "PIGains", "half_rule", "simc_pi", "amigo_pi", "fixed_order_objective"]


@dataclass(frozen=True)
class FOPDT:
    """First-order-plus-dead-time model ``K e^{-theta s} / (tau s + 1)``.

    Parameters
    ----------
    K : float
        Static gain, finite and non-zero.
    tau : float
        Time constant in seconds, > 0.
    theta : float
        Dead time in seconds, >= 0.
    """

    K: float
    tau: float
    theta: float

    def __post_init__(self) -> None:
        K = check_real("K", self.K)
        if K == 0.0:
            raise ValueError("K must be a finite non-zero number, got 0.0")
        theta = check_real("theta", self.theta)
        if theta < 0:
            raise ValueError(f"theta must be >= 0 (allowed range [0, inf)), got {theta!r}")
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "tau", check_positive("tau", self.tau))
        object.__setattr__(self, "theta", theta)

    def response(self, s: ArrayLike) -> NDArray[np.complex128]:
        """Frequency response ``K e^{-theta s}/(tau s + 1)`` at complex ``s`` (rad/s)."""
        s = np.asarray(s, dtype=np.complex128)
        return self.K * np.exp(-self.theta * s) / (self.tau * s + 1.0)


class PIGains(NamedTuple):
    """PI gains ``C = kp + ki/s`` (``ki`` in 1/s); ``tau_i = kp/ki`` in seconds."""

    kp: float
    ki: float

    @property
    def tau_i(self) -> float:
        """Integral time ``kp/ki`` in seconds."""
        return self.kp / self.ki


def half_rule(plant: Plant) -> FOPDT:
    """FOPDT model of ``K/(Ts+1)**n`` by Skogestad's half rule.

    The largest time constant is kept and half of the second largest is added
    to it; the other half and every smaller lag become dead time. For ``n``
    equal lags this gives ``tau = 1.5 T`` and ``theta = (n - 1.5) T``; for a
    non-integer ``n`` the same formula is used (the fractional remainder is
    read as a share of a lag), which needs ``n > 1.5``.

    Examples
    --------
    >>> half_rule(Plant())
    FOPDT(K=1.0, tau=30.0, theta=50.0)
    """
    if not isinstance(plant, Plant):
        raise ValueError(f"plant must be a fosp_utils.Plant, got {type(plant).__name__}")
    if plant.n <= 1.5:
        raise ValueError(f"the half rule needs plant.n > 1.5, got {plant.n!r}")
    return FOPDT(plant.K, 1.5 * plant.T, (plant.n - 1.5) * plant.T)


def simc_pi(model: FOPDT, tau_c: float | None = None) -> PIGains:
    """SIMC PI for an FOPDT model (Skogestad 2003, Eq. 27-28).

    ``Kc = tau / (K (tau_c + theta))`` and ``tau_I = min(tau, 4 (tau_c + theta))``.

    Parameters
    ----------
    model : FOPDT
        Needs ``theta > 0`` when ``tau_c`` is left at its default.
    tau_c : float, optional
        Desired closed-loop time constant in seconds; default ``theta``, the
        recommended choice for tight but robust control.

    Examples
    --------
    >>> g = simc_pi(FOPDT(1.0, 30.0, 50.0))
    >>> round(g.kp, 6), round(g.tau_i, 6)
    (0.3, 30.0)
    """
    tau_c = model.theta if tau_c is None else check_positive("tau_c", tau_c)
    if tau_c + model.theta <= 0:
        raise ValueError("tau_c + theta must be > 0; pass tau_c for a delay-free model")
    kc = model.tau / (model.K * (tau_c + model.theta))
    tau_i = min(model.tau, 4.0 * (tau_c + model.theta))
    return PIGains(kc, kc / tau_i)


def amigo_pi(model: FOPDT) -> PIGains:
    """AMIGO PI for an FOPDT model (Astrom and Hagglund 2004; 2006, Sec. 7).

    With ``L = theta`` and ``T = tau``:
    ``K Kc = 0.15 + (0.35 - L T / (L + T)**2) T / L`` and
    ``Ti = 0.35 L + 13 L T**2 / (T**2 + 12 L T + 7 L**2)``.

    Examples
    --------
    >>> g = amigo_pi(FOPDT(1.0, 30.0, 50.0))
    >>> round(g.kp, 6), round(g.tau_i, 4)
    (0.219375, 33.5714)
    """
    L, T = model.theta, model.tau
    if L <= 0:
        raise ValueError(f"AMIGO needs a dead time theta > 0, got {L!r}")
    kc = (0.15 + (0.35 - L * T / (L + T) ** 2) * T / L) / model.K
    ti = 0.35 * L + 13.0 * L * T**2 / (T**2 + 12.0 * L * T + 7.0 * L**2)
    return PIGains(kc, kc / ti)


def fixed_order_objective(
    lam: float, chi: float, plant: Plant | None = None,
    scenario: Scenario = PAPER_SCENARIO,
) -> Callable[[NDArray[np.float64]], NDArray[np.float64]]:
    """Batch objective ``(kp, ki) -> (ITAE, energy)`` of the exact loop at fixed ``lam, chi``.

    ``lam = 1, chi = plant.n`` is an integer PI without a predictor;
    ``lam = 1, chi < n`` the integer [PI] with the Smith-like predictor.
    Perfect model; unstable designs score ``(inf, inf)`` (as ``evaluate``).
    """
    plant = Plant() if plant is None else plant

    def f(X: NDArray[np.float64]) -> NDArray[np.float64]:
        out = np.empty((len(X), 2))
        for i, (kp, ki) in enumerate(np.asarray(X, dtype=float)):
            ev = evaluate(kp, ki, lam, chi, plant=plant, scenario=scenario)
            out[i] = ev.itae, ev.energy
        return out

    return f
