"""The exact loop as python-control frequency-response data.

The fractional loop has no finite transfer function, but its exact frequency
response on any grid of frequencies is cheap (:func:`fosp_utils.models.loop_responses`).
Wrapped in :class:`control.FrequencyResponseData`, it goes straight into
python-control's tools: ``control.bode_plot``, ``control.nyquist_plot``,
``control.stability_margins``.

* :func:`loop_frd`: the open loop ``L = Gc (G + G3)``, whose margins are those
  of the characteristic function ``Delta = 1 + L``;
* :func:`closed_loop_frd`: the four closed-loop maps as one two-input,
  two-output system, inputs ``(r, d)``, outputs ``(y, u)``, or one of them.

Python-control reads margins off the given frequency points (with linear
interpolation between them), so a dense grid gives accurate margins; the
exact ones are :func:`fosp_utils.stability.check_stability`'s.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fosp_utils._validate import check_choice
from fosp_utils.models import Design, Plant, _plants, as_design, loop_responses

# python-control (with the matplotlib and scipy.signal it imports) is most of
# the cost of importing this package; the exact engine never needs it, so it
# is imported where a function returns or reads one of its objects.
if TYPE_CHECKING:
    import control

__all__ = ["loop_frd", "closed_loop_frd", "TimeResult", "DEFAULT_OMEGA", "CLOSED_LOOP_MAPS"]

#: Default frequency grid in rad/s: 2,001 points, 1e-6 to 1e2 rad/s, which
#: covers the gain and phase crossovers of every design in the GA's box.
DEFAULT_OMEGA: NDArray[np.float64] = np.logspace(-6.0, 2.0, 2001)

#: Closed-loop maps by name: (output, input) of the loop of Fig. 1.
CLOSED_LOOP_MAPS: dict[str, tuple[str, str]] = {
    "yr": ("y", "r"),
    "yd": ("y", "d"),
    "ur": ("u", "r"),
    "ud": ("u", "d"),
}


def _omega(omega: ArrayLike | None) -> NDArray[np.float64]:
    if omega is None:
        return DEFAULT_OMEGA.copy()
    try:
        w = np.asarray(omega, dtype=float)
    except (TypeError, ValueError) as e:
        raise ValueError(f"omega must be a 1-d array of frequencies in rad/s, got {omega!r}") from e
    if w.ndim != 1 or w.size < 2 or not np.all(np.isfinite(w)) or not np.all(w > 0):
        raise ValueError("omega must be a 1-d array of at least 2 finite frequencies > 0 (rad/s)")
    if not np.all(np.diff(w) > 0):
        raise ValueError("omega must be strictly increasing")
    return w


def loop_frd(
    design: Design | float | None = None,
    *args: float | Plant | None,
    plant: Plant | None = None,
    model: Plant | None = None,
    omega: ArrayLike | None = None,
    **numbers: float,
) -> control.FrequencyResponseData:
    """Exact open-loop response ``L(i omega) = Gc (G + G3)`` as frequency-response data.

    Called as ``loop_frd(design, plant, model, omega=...)`` or with
    ``kp, ki, lam, chi`` in place of the design.

    Parameters
    ----------
    design : Design
        The controller and predictor (or ``kp`` followed by ``ki, lam, chi``).
    plant : Plant, optional
        Real plant; default the paper's ``1/(20 s + 1)**4``.
    model : Plant or None
        The predictor's model; ``None`` means a perfect model, for which
        ``L = Gc Gp1`` is formed directly (no cancellation).
    omega : array_like, optional
        Increasing frequencies in rad/s; default :data:`DEFAULT_OMEGA`.

    Returns
    -------
    control.FrequencyResponseData
        SISO, the characteristic function being ``1 + L``.
    """
    design, rest = as_design("loop_frd", design, args, 2, numbers)
    plant, model = _plants("loop_frd", rest, plant, model)
    w = _omega(omega)
    lr = loop_responses(1j * w, design, plant=plant, model=model)
    perfect = model is None or model == plant
    L = lr.Gc * lr.Gp1 if perfect else lr.Gc * (lr.G + lr.G3)
    import control

    return control.frd(L, w)


def closed_loop_frd(
    design: Design | float | None = None,
    *args: float | Plant | None,
    plant: Plant | None = None,
    model: Plant | None = None,
    omega: ArrayLike | None = None,
    map: str | None = None,
    **numbers: float,
) -> control.FrequencyResponseData:
    """Exact closed-loop maps as frequency-response data.

    Parameters
    ----------
    design, plant, model, omega
        As in :func:`loop_frd`.
    map : {"yr", "yd", "ur", "ud"} or None
        One map (SISO), or ``None`` for all four as one system with inputs
        ``("r", "d")`` and outputs ``("y", "u")``.

    Returns
    -------
    control.FrequencyResponseData
    """
    design, rest = as_design("closed_loop_frd", design, args, 2, numbers)
    plant, model = _plants("closed_loop_frd", rest, plant, model)
    if map is not None:
        check_choice("map", map, tuple(CLOSED_LOOP_MAPS))
    w = _omega(omega)
    lr = loop_responses(1j * w, design, plant=plant, model=model)
    import control

    if map is not None:
        return control.frd(getattr(lr, map), w)
    data = np.array([[lr.yr, lr.yd], [lr.ur, lr.ud]])
    return control.frd(data, w, inputs=["r", "d"], outputs=["y", "u"])


@runtime_checkable
class TimeResult(Protocol):
    """The one shape of every simulated result in the package.

    :class:`fosp_utils.simulate.Response`, :class:`fosp_utils.approx_sim.ApproxResult`
    and :class:`fosp_utils.smith.SmithResponse` subclass it (each is a frozen
    dataclass with fields of its own after these) and all carry

    * ``t``: the time grid in seconds, shape ``(N,)``;
    * ``y``, ``u``: plant output and controller output, shape ``(N,)``, or
      ``(m, N)`` for a batch of ``m`` designs;
    * ``r`` and ``d``: set point and input disturbance on ``t``, shape ``(N,)``
      (None when a result does not keep them);
    * ``itae`` (s^2) and ``energy`` (s): floats, or arrays of shape ``(m,)``;

    and convert to python-control's :class:`control.TimeResponseData` with
    :meth:`to_time_response`. ``isinstance(x, TimeResult)`` checks the
    attributes of any object.
    """

    t: NDArray[np.float64]
    y: NDArray[np.float64]
    u: NDArray[np.float64]
    r: NDArray[np.float64] | None
    d: NDArray[np.float64] | None
    itae: float | NDArray[np.float64]
    energy: float | NDArray[np.float64]

    def to_time_response(self) -> control.TimeResponseData:
        """The response as :class:`control.TimeResponseData`.

        Outputs ``("y", "u")``; inputs ``("r", "d")`` when the result keeps
        them. A batch becomes a multi-trace response, one trace per design.
        """
        y, u = np.asarray(self.y), np.asarray(self.u)
        outputs = np.stack([y, u])
        given = [(name, v) for name, v in (("r", self.r), ("d", self.d)) if v is not None]
        inputs = None
        if given:
            inputs = np.stack([np.broadcast_to(v, y.shape) for _, v in given])
        import control

        return control.TimeResponseData(
            self.t,
            outputs,
            inputs=inputs,
            output_labels=["y", "u"],
            input_labels=[name for name, _ in given] or None,
            multi_trace=y.ndim == 2,
            issiso=False,
            title=type(self).__name__,
        )
