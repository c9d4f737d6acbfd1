"""Numerical inverse Laplace transforms used by the exact simulator.

Two methods, each an object with the two steps of mpmath's design: it chooses
the abscissae ``s`` at which the caller evaluates ``F(s)``, then combines the
values into ``f(t)``. The caller may evaluate several transforms at the same
abscissae, which is what makes the simulator cheap: the four closed-loop maps
share every complex power.

:class:`Talbot`
    Fixed Talbot contour of Weideman and Trefethen (2006). Spectrally accurate
    for functions whose singularities lie on or near the negative real axis,
    including branch points at ``s = 0``, so it resolves the fast initial
    layers of fractional responses at any small ``t``. It fails when ``F`` has
    poles with imaginary part beyond about ``0.8 N / t``: the contour does not
    enclose them. We therefore use it only for short times.
:class:`FourierSeries`
    Damped Fourier-series (FFT) evaluation of the Bromwich integral on a
    uniform grid, with an asymptotic correction of the truncated tail. It
    places no condition on where the poles are (only that they lie left of the
    abscissa ``a``), but its raw truncation error decays slowly when ``f`` is
    singular at ``t = 0``. The tail correction (summation by parts of the
    omitted terms, see :meth:`FourierSeries.combine`) removes that error for
    ``t`` well away from 0, which is where we use it.

The two methods overlap on an interval of times, and comparing them there is
the simulator's self-check.

References
----------
J. A. C. Weideman and L. N. Trefethen, "Parabolic and hyperbolic contours for
computing the Bromwich integral", Math. Comp. 76 (2007) 1341-1356; the fixed
Talbot parameters are from Weideman and Trefethen, "Optimizing Talbot's
contours for the inversion of the Laplace transform", SIAM J. Numer. Anal. 44
(2006) 2342-2362.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from math import pi

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["Talbot", "FourierSeries", "talbot_invert", "fourier_invert"]

Transform = Callable[[NDArray[np.complex128]], NDArray[np.complex128]]

# Weideman-Trefethen (2006) optimal fixed-Talbot parameters.
_SIGMA, _MU, _ALPHA, _NU = -0.6122, 0.5017, 0.6407, 0.2645


@dataclass(frozen=True)
class Talbot:
    """Fixed Talbot contour ``s(theta) = (N/t)(sigma + mu theta cot(alpha theta) + i nu theta)``.

    Parameters
    ----------
    N : int
        Number of contour nodes (even, >= 4). The error decays like
        ``exp(-1.36 N)`` until rounding takes over, near ``N = 24``-32 in
        double precision.

    Notes
    -----
    ``f(t) ~ (2/t) Im sum_{theta_k > 0} exp(N z_k) F(s_k) z'(theta_k)``, with
    ``s = (N/t) z(theta)`` and midpoints ``theta_k`` of ``(0, pi)`` spaced
    ``2 pi / N``; the nodes with ``theta_k < 0`` are the complex
    conjugates and are folded in, so ``F`` is evaluated at ``N/2`` points per
    time. Requires ``F(conj s) = conj F(s)`` (a real-valued ``f``).
    """

    N: int = 32

    def __post_init__(self) -> None:
        if not isinstance(self.N, int | np.integer) or self.N < 4 or self.N % 2:
            raise ValueError(f"N must be an even integer >= 4, got {self.N!r}")

    def _theta(self) -> NDArray[np.float64]:
        k = np.arange(self.N // 2)
        return (k + 0.5) * (2.0 * pi / self.N)

    def nodes(self, t: ArrayLike) -> NDArray[np.complex128]:
        """Abscissae, shape ``(len(t), N/2)``, for times ``t > 0`` in seconds."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if np.any(t <= 0) or not np.all(np.isfinite(t)):
            raise ValueError("t must be finite and > 0 for Talbot inversion")
        th = self._theta()
        z = _SIGMA + _MU * th / np.tan(_ALPHA * th) + 1j * _NU * th
        return (self.N / t)[:, None] * z[None, :]

    def combine(self, t: ArrayLike, values: NDArray[np.complex128]) -> NDArray[np.float64]:
        """Combine ``F(nodes(t))`` into ``f(t)``."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        th = self._theta()
        z = _SIGMA + _MU * th / np.tan(_ALPHA * th) + 1j * _NU * th
        # dz/dtheta; with ds = (N/t) z' dtheta and spacing 2 pi/N the prefactor is 2/t.
        dz = _MU / np.tan(_ALPHA * th) - _MU * _ALPHA * th / np.sin(_ALPHA * th) ** 2 + 1j * _NU
        w = np.exp(self.N * z) * dz  # exp(s t) with s t = N z, independent of t
        # einsum, not @: a threaded BLAS call costs more than this small product.
        return (2.0 / t) * np.imag(np.einsum("...j,j->...", values, w))


@dataclass(frozen=True)
class FourierSeries:
    """Damped Fourier series of the Bromwich integral on a uniform grid.

    ``f(t_j) ~ (e^{a t_j} / P) Re[ F(a)/2 + sum_{k>=1} F(a + i k pi / P) e^{i k pi t_j / P} ]``
    on ``t_j = j dt``, ``j = 0 .. L-1``, with half-period ``P = L dt / 2``.

    Parameters
    ----------
    dt : float
        Grid spacing in seconds.
    L : int
        FFT length (even); the grid covers ``[0, 2P) = [0, L dt)``. Use only
        ``t`` up to about ``P``: beyond it the rounding amplified by
        ``e^{a t}`` grows.
    aliasing : float
        Target relative aliasing error ``e^{-2 a P}``; sets the abscissa ``a``.
    tail_terms : int
        Number of summation-by-parts terms used to add the omitted tail
        ``k >= L/2``; 0 disables the correction.
    tail_stride : int
        Spacing, in index units, of the extra samples beyond ``L/2`` from
        which the forward differences of the tail are computed.

    Notes
    -----
    The raw series is truncated at ``k = L/2``. The omitted tail
    ``S = sum_{k>=n} g_k z^k`` with ``g_k = F(s_k)``, ``z = e^{i pi t / P}``
    satisfies ``S = sum_m (Delta^m g)_n z^{n+m} / (1 - z)^{m+1}`` (repeated
    summation by parts). Because ``F`` is smooth and slowly varying beyond the
    loop's dynamics, the terms shrink like ``(p / (omega_N t))^m`` with
    ``omega_N = pi / dt``, so a few terms suffice for ``t`` of a few ``dt`` or
    more. Near ``t = 0`` the series diverges: use :class:`Talbot` there.
    """

    dt: float
    L: int
    aliasing: float = 1e-12
    tail_terms: int = 8
    tail_stride: int = 32

    def __post_init__(self) -> None:
        if not (self.dt > 0 and np.isfinite(self.dt)):
            raise ValueError(f"dt must be finite and > 0, got {self.dt!r}")
        if self.L < 8 or self.L % 2:
            raise ValueError(f"L must be an even integer >= 8, got {self.L!r}")
        if not (0 < self.aliasing < 1):
            raise ValueError(f"aliasing must lie in (0, 1), got {self.aliasing!r}")
        if self.tail_terms < 0:
            raise ValueError(f"tail_terms must be >= 0, got {self.tail_terms!r}")
        if self.tail_stride < 1:
            raise ValueError(f"tail_stride must be >= 1, got {self.tail_stride!r}")

    @property
    def half_period(self) -> float:
        """``P`` in seconds."""
        return self.L * self.dt / 2.0

    @property
    def abscissa(self) -> float:
        """Real part ``a`` of the Bromwich line in 1/s."""
        return -np.log(self.aliasing) / (2.0 * self.half_period)

    def nodes(self) -> NDArray[np.complex128]:
        """Abscissae ``s_k``: ``k = 0 .. L/2``, then ``L/2 + i tail_stride``."""
        n = self.L // 2
        extra = n + self.tail_stride * np.arange(1, max(self.tail_terms, 1))
        k = np.concatenate([np.arange(n + 1), extra])
        return self.abscissa + 1j * pi * k / self.half_period

    def combine(
        self, values: NDArray[np.complex128], n_out: int | None = None,
        *, overwrite: bool = False, out: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        """Combine ``F(nodes())`` into ``f`` on ``t_j = j dt``, ``j < n_out``.

        ``values`` may have leading batch dimensions; the last axis runs over
        the nodes. The value returned at ``t = 0`` is meaningless (the series
        converges to the mid-point of the periodic extension's jump there).
        With ``overwrite=True`` (a complex128 array only) ``values`` is used as
        scratch space, which saves a copy; the result is the same. ``out``, a
        float64 array of shape ``values.shape[:-1] + (L,)``, receives the
        inverse FFT; the result is then its view ``out[..., :n_out]``.
        """
        L, n = self.L, self.L // 2
        n_out = n if n_out is None else n_out
        if not 0 < n_out <= n:
            raise ValueError(f"n_out must lie in [1, L/2 = {n}], got {n_out!r}")
        if self.tail_terms:
            # before the Nyquist value below is cleared
            W = _difference_map(self.tail_terms, self.tail_stride)
            diffs = np.einsum("...j,mj->...m", values[..., n:], W)
        if overwrite and isinstance(values, np.ndarray) and values.dtype == np.complex128:
            X = values[..., : n + 1]
        else:
            X = np.array(values[..., : n + 1], dtype=np.complex128)
        X[..., n] = 0.0  # the Nyquist term goes into the tail instead
        series = np.fft.irfft(X, n=L, axis=-1, out=out)[..., :n_out]
        series *= L / 2.0
        if self.tail_terms:
            # Only the real part is needed, Re(d b) = Re d Re b - Im d Im b: real
            # vector-matrix products, about 8x faster than the explicit complex
            # sum. One row at a time, so that a row's result (the BLAS kernel
            # and its summation order) does not depend on the batch around it.
            br, bi = _tail_basis_parts(L, n_out, self.tail_terms)
            dr = np.ascontiguousarray(diffs.real)
            di = np.ascontiguousarray(diffs.imag)
            a, b = np.empty(n_out), np.empty(n_out)
            for idx in np.ndindex(*series.shape[:-1]):
                np.matmul(dr[idx], br, out=a)
                np.matmul(di[idx], bi, out=b)
                series[idx] += np.subtract(a, b, out=a)
        series *= _growth(self.abscissa, self.dt, self.half_period, n_out)
        return series


@lru_cache(maxsize=8)
def _difference_map(terms: int, stride: int) -> NDArray[np.float64]:
    """Matrix taking ``g(n + i stride)``, ``i < terms``, to ``Delta^m g(n)``, ``m < terms``.

    Unit-step differences of order m of a smooth, slowly varying ``g`` are
    tiny and, taken directly, pure rounding. Instead interpolate ``g`` by a
    polynomial through samples ``stride`` apart, ``p(x) = sum_j a_j x^j`` with
    ``x = (k - n) / stride``, and difference the polynomial exactly:
    ``Delta^m x^j |_0 = m! S(j, m) / stride^j`` (Stirling numbers of the
    second kind), so ``Delta^m g(n) ~ sum_j m! S(j, m) a_j / stride^j``.
    """
    x = np.arange(terms, dtype=float)
    vinv = np.linalg.inv(np.vander(x, terms, increasing=True))
    S = np.zeros((terms, terms))
    S[0, 0] = 1.0
    for j in range(1, terms):
        for m in range(1, j + 1):
            S[j, m] = m * S[j - 1, m] + S[j - 1, m - 1]
    fact = np.cumprod(np.r_[1.0, np.arange(1, terms)])
    E = np.array([[fact[m] * S[j, m] / float(stride) ** j for j in range(terms)]
                  for m in range(terms)])
    W = E @ vinv
    W.setflags(write=False)
    return W


@lru_cache(maxsize=8)
def _tail_basis(L: int, n_out: int, terms: int) -> NDArray[np.complex128]:
    """Rows ``z^(n+m) / (1 - z)^(m+1)``, ``m < terms``, at ``z = e^{i pi j / n}``.

    Zero at ``j = 0``, where the expansion does not exist.
    """
    n = L // 2
    j = np.arange(n_out)
    z = np.exp(1j * np.pi * j / n)
    inv = np.zeros_like(z)
    inv[1:] = 1.0 / (1.0 - z[1:])
    rows = np.empty((terms, n_out), dtype=np.complex128)
    rows[0] = np.where(j % 2 == 0, 1.0, -1.0) * inv  # z^n = e^{i pi j}
    for m in range(1, terms):
        rows[m] = rows[m - 1] * z * inv
    rows.setflags(write=False)
    return rows


@lru_cache(maxsize=8)
def _tail_basis_parts(L: int, n_out: int, terms: int) -> tuple[NDArray, NDArray]:
    """Real and imaginary parts of :func:`_tail_basis`, contiguous."""
    rows = _tail_basis(L, n_out, terms)
    br, bi = np.ascontiguousarray(rows.real), np.ascontiguousarray(rows.imag)
    br.setflags(write=False)
    bi.setflags(write=False)
    return br, bi


@lru_cache(maxsize=8)
def _growth(a: float, dt: float, P: float, n_out: int) -> NDArray[np.float64]:
    g = np.exp(a * dt * np.arange(n_out)) / P
    g.setflags(write=False)
    return g


def talbot_invert(F: Transform, t: ArrayLike, N: int = 32) -> NDArray[np.float64]:
    """Invert ``F`` at times ``t > 0`` (seconds) on the fixed Talbot contour."""
    m = Talbot(N)
    s = m.nodes(t)
    return m.combine(t, F(s))


def fourier_invert(
    F: Transform, dt: float, L: int, n_out: int | None = None, **kwargs: float
) -> NDArray[np.float64]:
    """Invert ``F`` on the grid ``j dt`` by the tail-corrected Fourier series."""
    m = FourierSeries(dt, L, **kwargs)
    return m.combine(F(m.nodes()), n_out)
