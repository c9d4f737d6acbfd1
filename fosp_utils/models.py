"""Plant, controller and predictor models and their exact frequency responses.

Everything here is evaluated on the principal branch of the complex power,
``z**a = exp(a * Log z)`` with ``-pi < Im Log z <= pi``. On the closed right
half plane this is the branch every formula of the paper assumes, and it is
analytic off the negative real axis, which is what the contour inversions in
:mod:`fosp_utils.invlap` need.

Notation (paper, Eq. 1-6):

* plant ``G = K / (T s + 1)**n``;
* controller ``Gc = (kp + ki/s)**lam``;
* predictor, built on a model ``(Km, Tm, nm)`` of the plant:
  ``Gp1 = Km / (Tm s + 1)**chi`` and ``Gp2 = 1 / (Tm s + 1)**(nm - chi)``;
* ``G3 = Gp1 * (1 - Gp2)``, the predictor's feedback path.

The loop equations of Fig. 1 are ``u = Gc (r - y - G3 u)`` and
``y = G (u + d)``, where ``u`` is the controller output and the plant input is
``u + d``. With the characteristic function ``Delta = 1 + Gc (G + G3)``:

* ``Y/R = G Gc / Delta``, ``Y/D = G (1 + Gc G3) / Delta``,
* ``U/R = Gc / Delta``, ``U/D = -Gc G / Delta``.

With a perfect model ``G + G3 = Gp1``, so ``Delta = 1 + Gc Gp1``: the slow part
``Gp2`` leaves the characteristic equation, exactly as the delay does in a
Smith predictor.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fosp_utils._validate import check_half_open, check_open_interval, check_positive, check_real

if TYPE_CHECKING:  # python-control is imported where it is used (see fosp_utils.lti)
    import control

__all__ = [
    "Plant",
    "Design",
    "as_design",
    "LoopResponses",
    "plant_response",
    "fopi_response",
    "predictor_responses",
    "loop_responses",
    "equivalent_controller",
    "LAMBDA_RANGE",
    "CHI_MIN",
]

#: Open interval allowed for the controller order lambda (paper, Eq. 2).
LAMBDA_RANGE: tuple[float, float] = (0.0, 2.0)
#: chi must exceed this; its upper limit is the model order nm.
CHI_MIN: float = 0.0


@dataclass(frozen=True)
class Plant:
    """High-order lag ``K / (T s + 1)**n``.

    Parameters
    ----------
    K : float
        Static gain (output units per input unit). Any finite non-zero value.
    T : float
        Time constant in seconds, > 0.
    n : float
        Order, any real > 0 (the paper's class has n >= 3; non-integer orders
        are allowed because the real order is never known exactly).

    The defaults are the paper's example, ``1 / (20 s + 1)**4`` (Eq. 11).
    """

    K: float = 1.0
    T: float = 20.0
    n: float = 4.0

    def __post_init__(self) -> None:
        K = check_real("K", self.K)
        if K == 0.0:
            raise ValueError("K must be a finite non-zero number (allowed: K != 0), got 0.0")
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "T", check_positive("T", self.T))
        object.__setattr__(self, "n", check_positive("n", self.n))

    def response(self, s: ArrayLike) -> NDArray[np.complex128]:
        """Exact frequency response ``G(s)``; see :func:`plant_response`."""
        return plant_response(s, self)

    def to_tf(self) -> control.TransferFunction:
        """The plant as a :class:`control.TransferFunction`, for an integer order.

        Returns
        -------
        control.TransferFunction
            ``K / (T s + 1)**n``, numerator and denominator in powers of ``s``.

        Raises
        ------
        ValueError
            If ``n`` is not an integer: ``(T s + 1)**n`` is then irrational and
            has no finite transfer function. Use :meth:`response` for its exact
            frequency response, or :func:`fosp_utils.approx.approx_lag` for a
            rational approximation.
        """
        n = round(self.n)
        if self.n != n:
            raise ValueError(
                f"n must be an integer for a transfer function, got n = {self.n!r}: "
                "(T s + 1)**n is irrational for a non-integer order (use Plant.response "
                "for the exact frequency response or fosp_utils.approx.approx_lag)"
            )
        import control

        den = np.poly1d([self.T, 1.0]) ** n
        return control.tf([self.K], den.coeffs.tolist())


@dataclass(frozen=True)
class Design:
    """One controller-and-predictor design ``(kp, ki, lam, chi)``.

    Parameters
    ----------
    kp : float
        Proportional gain of the inner PI, > 0.
    ki : float
        Integral gain of the inner PI in 1/s, > 0.
    lam : float
        Order of the [PI] controller, in the open interval (0, 2).
    chi : float
        Order of the predictor's fast part ``Gp1``; checked against the model
        order by :meth:`check_chi`.
    """

    kp: float
    ki: float
    lam: float
    chi: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "kp", check_positive("kp", self.kp))
        object.__setattr__(self, "ki", check_positive("ki", self.ki))
        object.__setattr__(self, "lam", check_open_interval("lam", self.lam, *LAMBDA_RANGE))
        object.__setattr__(self, "chi", check_real("chi", self.chi))

    def check_chi(self, model: Plant) -> None:
        """Raise unless ``0 < chi <= model.n``."""
        check_half_open("chi", self.chi, CHI_MIN, model.n)

    def __iter__(self) -> Iterator[float]:
        """``kp, ki, lam, chi``, so that ``kp, ki, lam, chi = design`` works."""
        return iter((self.kp, self.ki, self.lam, self.chi))


_DESIGN_NAMES = ("kp", "ki", "lam", "chi")


def as_design(
    func: str,
    design: object,
    args: tuple,
    max_rest: int,
    numbers: dict[str, object] | None = None,
) -> tuple[Design, tuple]:
    """Split a public function's arguments into a design and the positional rest.

    The public functions take either ``f(design, *rest)`` with a
    :class:`Design`, or the older ``f(kp, ki, lam, chi, *rest)`` with the four
    numbers, by position or by keyword (``f(kp=..., ki=..., lam=..., chi=...)``);
    every form gives the same :class:`Design`, hence the same result bit for
    bit.

    Parameters
    ----------
    func : str
        Name of the calling function, for the error messages.
    design : Design, float or None
        The first positional argument (None if none was given).
    args : tuple
        The remaining positional arguments.
    max_rest : int
        How many positional arguments may follow the design (e.g. 2 for
        ``plant, model``).
    numbers : dict, optional
        Keyword arguments among ``kp, ki, lam, chi``.

    Returns
    -------
    (Design, tuple)
        The design and the positional arguments after it.
    """
    numbers = dict(numbers or {})
    unknown = sorted(set(numbers) - set(_DESIGN_NAMES))
    if unknown:
        raise ValueError(f"{func} got unexpected keyword argument(s) {unknown}")
    if isinstance(design, Design):
        if numbers:
            raise ValueError(
                f"{func} got a Design and also {sorted(numbers)}; give one or the other"
            )
        rest = args
    else:
        # None with positional arguments after it is an explicit (bad) kp
        pos = ([] if design is None and not args else [design]) + list(args)
        k = len(_DESIGN_NAMES) - len(numbers)
        if set(numbers) != set(_DESIGN_NAMES[k:]) or len(pos) < k or any(
            isinstance(a, Design) for a in pos[:k]
        ):
            raise ValueError(
                f"{func} takes design=Design(kp, ki, lam, chi), or the four numbers "
                f"kp, ki, lam, chi (by position, then by keyword), as its first argument(s); "
                f"got {tuple(pos[:4])!r} and keywords {sorted(numbers)}"
            )
        values = dict(zip(_DESIGN_NAMES, pos[:k], strict=False)) | numbers
        design, rest = Design(**values), tuple(pos[k:])
    if len(rest) > max_rest:
        raise ValueError(
            f"{func} takes at most {max_rest} positional argument(s) after the design "
            f"(the others are keyword-only), got {len(rest)}"
        )
    return design, rest


def _as_complex(s: ArrayLike) -> NDArray[np.complex128]:
    return np.asarray(s, dtype=np.complex128)


def _log_lag(s: NDArray[np.complex128], T: float) -> NDArray[np.complex128]:
    # log1p keeps full relative accuracy when |T s| is tiny, which matters for
    # 1 - Gp2 near s = 0 (stability indentation, slow tails).
    return np.log1p(T * s)


def plant_response(s: ArrayLike, plant: Plant) -> NDArray[np.complex128]:
    """Exact ``G(s) = K / (T s + 1)**n`` on the principal branch.

    Parameters
    ----------
    s : array_like of complex
        Laplace variable in rad/s.
    plant : Plant

    Returns
    -------
    ndarray of complex
    """
    s = _as_complex(s)
    return plant.K * np.exp(-plant.n * _log_lag(s, plant.T))


def fopi_response(s: ArrayLike, kp: float, ki: float, lam: float) -> NDArray[np.complex128]:
    """Exact fractional [PI] controller ``(kp + ki/s)**lam``.

    Off the negative real axis this equals ``s**-lam (kp s + ki)**lam`` (both
    on principal branches), the form used in Eq. (7) of the paper.

    Parameters
    ----------
    s : array_like of complex
        Laplace variable in rad/s, non-zero.
    kp, ki, lam : float
        Gains and order; see :class:`Design`.
    """
    s = _as_complex(s)
    # ki (1/s), not ki/s: a product by the reciprocal, which the batched
    # engine keeps per grid, costs a seventh of a complex division.
    q = np.ascontiguousarray(kp + ki * (1.0 / s), dtype=np.complex128).reshape(1, -1)
    lam_row = np.array([[lam]], dtype=float)
    r2, sq = np.empty(q.shape), np.empty(q.shape)
    return fopi_power_inplace(q, lam_row, r2, sq).reshape(s.shape)


def fopi_power_inplace(q: NDArray[np.complex128], lam: NDArray[np.float64],
                       r2: NDArray[np.float64], sq: NDArray[np.float64]) -> NDArray[np.complex128]:
    """``q <- q**lam = exp(lam log q)`` row by row, in place; returns ``q``.

    The kernel of :func:`fopi_response` and of the batched engine
    (:mod:`fosp_utils.exact`), which therefore agree bit for bit.

    ``log q = log(|q|^2) / 2 + i atan2(Im q, Re q)``, one real logarithm and
    one ``atan2`` instead of the C library's complex logarithm, which costs
    twice as much (0.39 against about 0.2 ms per design on the paper's 10,680
    abscissae, measured 2026-12-18 on a 2-core AMD EPYC): the library takes
    extra precision where ``|q|`` is near 1. There the real part here has an
    absolute error of a few ulps of 1, which ``exp`` turns into a relative
    error of ``Gc`` of the same few ulps. Elements whose ``|q|^2`` overflows,
    underflows or is not a normal number fall back to the complex logarithm,
    element by element, so that a row's result never depends on the rows
    beside it.

    Parameters
    ----------
    q : ndarray of complex128, shape (m, n), C-contiguous
        ``kp + ki / s`` of ``m`` designs at ``n`` abscissae; overwritten.
    lam : ndarray of float, shape (m, 1)
        Each row's order.
    r2, sq : ndarray of float, shape (m, n)
        Scratch space.
    """
    parts = q.view(np.float64).reshape(*q.shape, 2)
    re, im = parts[..., 0], parts[..., 1]
    fallback = None
    with np.errstate(over="ignore", under="ignore", divide="ignore", invalid="ignore"):
        np.multiply(re, re, out=r2)
        np.add(r2, np.multiply(im, im, out=sq), out=r2)
        if not (r2.min() >= _TINY and r2.max() <= _HUGE):  # also NaN; rare: test in bulk first
            rows, cols = np.nonzero(~(r2 >= _TINY) | ~(r2 <= _HUGE))
            fallback = lam[rows, 0] * np.log(q[rows, cols])
        np.log(r2, out=r2)
    np.arctan2(im, re, out=im)
    np.multiply(r2, 0.5 * lam, out=re)  # 0.5 lam is exact, so this is lam (r2 / 2)
    np.multiply(im, lam, out=im)
    if fallback is not None:
        q[rows, cols] = fallback
    return np.exp(q, out=q)


_TINY = float(np.finfo(np.float64).tiny)
_HUGE = float(np.finfo(np.float64).max)


def predictor_responses(
    s: ArrayLike, chi: float, model: Plant
) -> tuple[NDArray[np.complex128], NDArray[np.complex128], NDArray[np.complex128]]:
    """Return ``(Gp1, Gp2, 1 - Gp2)`` of the Smith-like predictor.

    ``1 - Gp2`` is computed with ``expm1`` so that it keeps its relative
    accuracy as ``s -> 0``, where it vanishes like ``(nm - chi) Tm s``.
    """
    s = _as_complex(s)
    L = _log_lag(s, model.T)
    gp1 = model.K * np.exp(-chi * L)
    x = -(model.n - chi) * L
    gp2 = np.exp(x)
    one_minus_gp2 = 1.0 - gp2
    # expm1 costs twice exp; only small |x| (s near 0) needs it.
    small = np.abs(x) < 0.5
    if np.any(small):
        one_minus_gp2[small] = -np.expm1(x[small])
    return gp1, gp2, one_minus_gp2


class LoopResponses(NamedTuple):
    """Exact frequency responses of every block and closed-loop map.

    All fields are complex arrays of the shape of ``s``.
    """

    Gc: NDArray[np.complex128]
    G: NDArray[np.complex128]
    Gp1: NDArray[np.complex128]
    Gp2: NDArray[np.complex128]
    G3: NDArray[np.complex128]
    delta: NDArray[np.complex128]
    yr: NDArray[np.complex128]
    yd: NDArray[np.complex128]
    ur: NDArray[np.complex128]
    ud: NDArray[np.complex128]


def loop_responses(
    s: ArrayLike,
    design: Design | float | None = None,
    *args: float | Plant | None,
    plant: Plant | None = None,
    model: Plant | None = None,
    **numbers: float,
) -> LoopResponses:
    """Exact closed-loop frequency responses of the structure of Fig. 1.

    Called as ``loop_responses(s, design, plant, model=None)`` or, equivalently,
    ``loop_responses(s, kp, ki, lam, chi, plant, model=None)``.

    Parameters
    ----------
    s : array_like of complex
        Laplace variable in rad/s (non-zero).
    design : Design
        The design (or ``kp`` followed by ``ki, lam, chi``); see :class:`Design`.
    plant : Plant, optional
        The real plant ``G``; default the paper's ``1/(20 s + 1)**4``.
    model : Plant or None
        The predictor's model. ``None`` means a perfect model (``model = plant``).

    Returns
    -------
    LoopResponses
        ``yr = Y/R``, ``yd = Y/D``, ``ur = U/R``, ``ud = U/D`` and the blocks.

    Notes
    -----
    With a perfect model the characteristic function is formed as
    ``1 + Gc Gp1`` directly, which is algebraically identical to
    ``1 + Gc (G + G3)`` but free of the cancellation ``G - Gp1 Gp2``.
    """
    design, rest = as_design("loop_responses", design, args, 2, numbers)
    plant, model = _plants("loop_responses", rest, plant, model)
    kp, ki, lam, chi = design
    s = _as_complex(s)
    perfect = model is None or model == plant
    model = plant if model is None else model
    gc = fopi_response(s, kp, ki, lam)
    gp1, gp2, one_minus_gp2 = predictor_responses(s, chi, model)
    g3 = gp1 * one_minus_gp2
    if perfect:
        g = gp1 * gp2
        delta = 1.0 + gc * gp1
    else:
        g = plant_response(s, plant)
        delta = 1.0 + gc * (g + g3)
    inv = 1.0 / delta
    ur = gc * inv
    yr = g * ur
    ud = -g * ur
    yd = g * (1.0 + gc * g3) * inv
    return LoopResponses(gc, g, gp1, gp2, g3, delta, yr, yd, ur, ud)


def _plants(
    func: str, rest: tuple, plant: Plant | None, model: Plant | None
) -> tuple[Plant, Plant | None]:
    """Merge positional ``(plant, model)`` with the keywords; check their types."""
    names = ("plant", "model")
    given = {"plant": plant, "model": model}
    for name, value in zip(names, rest, strict=False):
        if given[name] is not None:
            raise ValueError(f"{func} got {name} both by position and by keyword")
        given[name] = value
    plant, model = given["plant"], given["model"]
    plant = Plant() if plant is None else plant
    if not isinstance(plant, Plant):
        raise ValueError(f"plant must be a fosp_utils.Plant, got {type(plant).__name__}")
    if model is not None and not isinstance(model, Plant):
        raise ValueError(f"model must be a fosp_utils.Plant or None, got {type(model).__name__}")
    return plant, model


def equivalent_controller(
    s: ArrayLike,
    design: Design | float | None = None,
    *args: float | Plant,
    model: Plant | None = None,
    **numbers: float,
) -> NDArray[np.complex128]:
    """Equivalent feedback controller ``Gec = Gc / (1 + Gc G3)`` of Eq. (5) / Fig. 3.

    Called as ``equivalent_controller(s, design, model)`` or
    ``equivalent_controller(s, kp, ki, lam, chi, model)``; ``model`` (a
    :class:`Plant`) defaults to the paper's plant.
    """
    design, rest = as_design("equivalent_controller", design, args, 1, numbers)
    if rest:
        if model is not None:
            raise ValueError("equivalent_controller got model both by position and by keyword")
        model = rest[0]
    model = Plant() if model is None else model
    if not isinstance(model, Plant):
        raise ValueError(f"model must be a fosp_utils.Plant, got {type(model).__name__}")
    kp, ki, lam, chi = design
    s = _as_complex(s)
    gc = fopi_response(s, kp, ki, lam)
    gp1, _, one_minus_gp2 = predictor_responses(s, chi, model)
    return gc / (1.0 + gc * gp1 * one_minus_gp2)
