"""The test scenario: a set-point step, a later input-disturbance step, a horizon.

The paper (Sec. 4) applies a unit set-point step at 5 s and an input
disturbance of amplitude 5 at 500 s, and integrates the objectives over the
whole run. We read the run length as 1000 s (its figures end there).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from fosp_utils._validate import check_positive, check_real

__all__ = ["Scenario", "PAPER_SCENARIO"]


@dataclass(frozen=True)
class Scenario:
    """Reference and disturbance steps and the simulation horizon.

    Parameters
    ----------
    t_r : float
        Time of the set-point step in seconds, >= 0.
    r : float
        Set-point step amplitude (output units), finite.
    t_d : float
        Time of the input-disturbance step in seconds, >= t_r.
    d : float
        Disturbance amplitude (plant-input units), finite. It enters at the
        plant input: the plant sees ``u + d``.
    t_end : float
        Horizon in seconds, > t_d. ITAE and energy are integrated over
        ``[0, t_end]``.
    dt : float
        Spacing of the returned time grid in seconds (default 1/8 s). The step
        times and the horizon must be integer multiples of it. The exact
        simulator's values on the grid do not depend on it; it sets the
        resolution of the output and of the part of the objectives integrated
        by Simpson's rule on the grid, whose error the simulator estimates
        (``Response.error``). 1/8 s resolves the fastest closed-loop
        dynamics of the designs in the GA's box (a few rad/s) and keeps an
        evaluation at a few milliseconds.

    At least one of ``r`` and ``d`` must be non-zero: a scenario with no
    step has an identically zero response and nothing to score.

    Raises
    ------
    ValueError
        For any field that is not a finite real number (see
        :mod:`fosp_utils._validate`) or out of its range.
    """

    t_r: float = 5.0
    r: float = 1.0
    t_d: float = 500.0
    d: float = 5.0
    t_end: float = 1000.0
    dt: float = 1.0 / 8.0

    def __post_init__(self) -> None:
        t_r = check_real("t_r", self.t_r)
        if t_r < 0:
            raise ValueError(f"t_r must be >= 0 (allowed range [0, inf)), got {t_r!r}")
        t_d = check_real("t_d", self.t_d)
        if t_d < t_r:
            raise ValueError(f"t_d must be >= t_r = {t_r} (allowed range [t_r, t_end)), got {t_d}")
        t_end = check_real("t_end", self.t_end)
        if t_end <= t_d:
            raise ValueError(f"t_end must be > t_d = {t_d} (allowed range (t_d, inf)), got {t_end}")
        dt = check_positive("dt", self.dt)
        for name, value in (("t_r", t_r), ("t_d", t_d), ("t_end", t_end)):
            k = value / dt
            if abs(k - round(k)) > 1e-9 * max(1.0, k):
                raise ValueError(
                    f"{name} = {value} must be an integer multiple of dt = {dt}; "
                    "choose dt so that every event lies on the time grid"
                )
        r = check_real("r", self.r)
        d = check_real("d", self.d)
        if r == 0.0 and d == 0.0:
            raise ValueError(
                "r and d are both 0: the scenario has no step (give a set-point step r "
                "or a disturbance step d, finite and non-zero)"
            )
        object.__setattr__(self, "t_r", t_r)
        object.__setattr__(self, "r", r)
        object.__setattr__(self, "t_d", t_d)
        object.__setattr__(self, "d", d)
        object.__setattr__(self, "t_end", t_end)
        object.__setattr__(self, "dt", dt)

    @property
    def n_steps(self) -> int:
        """Number of grid intervals over the horizon."""
        return round(self.t_end / self.dt)

    def time(self) -> NDArray[np.float64]:
        """The uniform time grid ``0, dt, ..., t_end`` in seconds."""
        return np.arange(self.n_steps + 1) * self.dt

    def reference(self, t: NDArray[np.float64]) -> NDArray[np.float64]:
        """Set point ``r(t)``; right-continuous at the step."""
        return np.where(t >= self.t_r, self.r, 0.0)

    def disturbance(self, t: NDArray[np.float64]) -> NDArray[np.float64]:
        """Input disturbance ``d(t)``; right-continuous at the step."""
        return np.where(t >= self.t_d, self.d, 0.0)


#: The paper's scenario (Sec. 4): unit step at 5 s, disturbance 5 at 500 s, 1000 s.
PAPER_SCENARIO = Scenario()
