"""Input checks shared by the public functions.

Every check raises :class:`ValueError` whose message names the parameter and
the allowed range, so a bad call fails at the boundary instead of producing a
silently wrong number deep inside an inversion.

Only real numbers are accepted: Python ``int`` and ``float``, numpy integer
and floating scalars, and 0-d arrays of those. ``bool`` (a subclass of
``int``), strings, bytes, complex numbers and ``None`` are refused rather
than converted, because ``float(True) == 1.0`` and ``float("1.5") == 1.5``
would turn a wrong call into a plausible number.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "check_real",
    "check_positive",
    "check_open_interval",
    "check_half_open",
    "check_int",
    "check_choice",
]


def _real_scalar(name: str, value: object) -> float:
    if isinstance(value, np.ndarray):
        if value.ndim != 0:
            raise ValueError(f"{name} must be a real number, got an array of shape {value.shape}")
        value = value[()]
    if isinstance(value, bool | np.bool_) or not isinstance(
        value, int | float | np.integer | np.floating
    ):
        raise ValueError(f"{name} must be a real number (int or float), got {value!r}")
    try:
        return float(value)
    except OverflowError as e:
        raise ValueError(f"{name} must be a finite real number, got an integer too large "
                         "for a float") from e


def check_real(name: str, value: object) -> float:
    """Return ``value`` as a float, or raise if it is not a finite real number."""
    v = _real_scalar(name, value)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be a finite real number, got {v!r}")
    return v


def check_positive(name: str, value: object) -> float:
    """Finite and > 0."""
    v = check_real(name, value)
    if v <= 0.0:
        raise ValueError(f"{name} must be > 0 (allowed range (0, inf)), got {v!r}")
    return v


def check_open_interval(name: str, value: object, lo: float, hi: float) -> float:
    """Finite and strictly inside (lo, hi)."""
    v = check_real(name, value)
    if not (lo < v < hi):
        raise ValueError(f"{name} must lie in the open interval ({lo}, {hi}), got {v!r}")
    return v


def check_half_open(name: str, value: object, lo: float, hi: float) -> float:
    """Finite and inside (lo, hi]."""
    v = check_real(name, value)
    if not (lo < v <= hi):
        raise ValueError(f"{name} must lie in the interval ({lo}, {hi}], got {v!r}")
    return v


def check_int(name: str, value: object, lo: int = 1, hi: int | None = None) -> int:
    """An integer (Python or numpy, not bool) in ``[lo, hi]``; returned as ``int``."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value[()]
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    v = int(value)
    if v < lo or (hi is not None and v > hi):
        upper = "inf)" if hi is None else f"{hi}]"
        raise ValueError(f"{name} must be an integer in [{lo}, {upper}, got {v}")
    return v


def check_choice(name: str, value: object, choices: tuple[str, ...] | list[str]) -> str:
    """One of the strings ``choices``."""
    if not isinstance(value, str) or value not in choices:
        raise ValueError(f"{name} must be one of {tuple(choices)}, got {value!r}")
    return value
