"""Closed-loop simulation of the rational-approximation route (``method="approx"``).

The loop of Fig. 1, ``u = Gc (r - y - G3 u)``, ``y = G (u + d)`` with
``G3 = Gp1 (1 - Gp2)``, is assembled in state space from the rational blocks
of :mod:`fosp_utils.approx` and simulated by exact zero-order-hold
discretisation at ``scenario.dt``. The scenario's inputs are steps on the time
grid, hence piecewise constant, so the grid values are exact for the rational
loop (up to rounding): no integration error is added to the approximation
error.

Predictor assembly
------------------
The default ``predictor="consistent"`` builds ``G3 = Gp1_hat - Gm_hat`` with
``Gm_hat = approx_lag(Tm, nm, Km)``, i.e. it uses ``Gp1 Gp2 = Km/(Tm s+1)**nm``
exactly as the algebra does. With a perfect model the plant's own rational
form is that same ``Gm_hat``, so ``G + G3 = Gp1_hat`` holds exactly and the
slow part leaves the characteristic equation as it does in the exact loop.
For an integer ``nm`` (the paper's 4) ``Gm_hat`` is exact. ``"product"``
instead forms ``Gp1_hat (1 - Gp2_hat)`` from two independent approximations,
as a block diagram with two approximated blocks would; it leaves a small
mismatch ``G - Gp1_hat Gp2_hat`` in the loop.

Metrics
-------
:class:`ApproxResult` carries ``energy``, the control energy
``int_0^t_end u(t)**2 dt`` of the rational loop integrated exactly (Van Loan's
block exponential per grid step), so the fast layer of ``u`` just after the
set-point step is not lost between grid points, and ``itae``,
``int_0^t_end t |r(t) - y(t)| dt`` by the trapezoidal rule on the grid (``y``
has no thin layer: as such grids are refined, ITAE settles to about 1e-11
relative, while a grid trapezoid of the energy converges only like ``dt``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import control
import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from fosp_utils.approx import ApproxSettings, approx_fopi, approx_lag
from fosp_utils.lti import TimeResult
from fosp_utils.models import Design, Plant, _plants, as_design
from fosp_utils.scenario import PAPER_SCENARIO, Scenario

__all__ = [
    "UnstableApproximationError",
    "ApproxBlocks",
    "ApproxResult",
    "PREDICTORS",
    "build_blocks",
    "closed_loop",
    "simulate_approx",
    "direct_port_simulate",
    "DIRECT_PORT_SETTINGS",
    "DIRECT_PORT_DT",
]


class UnstableApproximationError(ValueError):
    """The rational loop is unstable although the call itself is valid."""

#: The naive port of the paper's set-up: FOMCON's Oustaloup defaults.
DIRECT_PORT_SETTINGS = ApproxSettings(method="oustaloup", wb=1e-3, wh=1e3, order=5)
#: The paper's Simulink fixed step in seconds.
DIRECT_PORT_DT = 0.0005
#: Steps propagated per vectorised block in the ZOH recursion.
_BLOCK = 64


@dataclass(frozen=True)
class ApproxBlocks:
    """Rational blocks of one design (all :class:`control.StateSpace`, SISO).

    ``Gp2`` is the method's own approximation of ``(Tm s+1)**-(nm-chi)``; the
    loop uses it only with ``predictor="product"``.
    """

    Gc: control.StateSpace
    Gp1: control.StateSpace
    Gp2: control.StateSpace
    G3: control.StateSpace
    G: control.StateSpace


@dataclass(frozen=True)
class ApproxResult(TimeResult):
    """Time response of the rational loop.

    Attributes
    ----------
    t : ndarray
        Time grid in seconds (``scenario.time()`` for :func:`simulate_approx`).
    y, u : ndarray
        Plant output and controller output on ``t``; right-continuous at the
        steps.
    r : ndarray
        Set point on ``t``.
    energy : float
        ``int_0^t_end u**2 dt``: exact for the rational loop in
        :func:`simulate_approx`, trapezoidal in :func:`direct_port_simulate`.
    blocks : ApproxBlocks
    system : control.StateSpace
        Closed loop, inputs ``(r, d)``, outputs ``(y, u)``.
    d : ndarray
        Input disturbance on ``t``.
    """

    t: NDArray[np.float64]
    y: NDArray[np.float64]
    u: NDArray[np.float64]
    r: NDArray[np.float64]
    energy: float
    blocks: ApproxBlocks
    system: control.StateSpace
    d: NDArray[np.float64] | None = None

    @property
    def itae(self) -> float:
        """``int t |r - y| dt`` over the grid, trapezoidal rule (s^2 times output units)."""
        return float(np.trapezoid(self.t * np.abs(self.r - self.y), self.t))


def _g3_consistent(gp1: control.StateSpace, model: Plant, chi: float, s: ApproxSettings):
    return control.parallel(gp1, -approx_lag(model.T, model.n, model.K, s))


def _g3_product(gp1: control.StateSpace, model: Plant, chi: float, s: ApproxSettings):
    gp2 = _gp2(model, chi, s)
    return control.series(control.parallel(control.ss([], [], [], [[1.0]]), -gp2), gp1)


def _gp2(model: Plant, chi: float, s: ApproxSettings) -> control.StateSpace:
    rest = model.n - chi
    if rest <= 0.0:
        return control.ss([], [], [], [[1.0]])
    return approx_lag(model.T, rest, 1.0, s)


#: How ``G3`` is formed: ``name -> builder(Gp1_hat, model, chi, settings)``.
PREDICTORS: dict[str, Callable[..., control.StateSpace]] = {
    "consistent": _g3_consistent,
    "product": _g3_product,
}


def build_blocks(
    design: Design | float | None = None,
    *args: float | Plant | None,
    plant: Plant | None = None,
    model: Plant | None = None,
    settings: ApproxSettings | None = None,
    predictor: str = "consistent",
    **numbers: float,
) -> ApproxBlocks:
    """Rational blocks ``Gc, Gp1, Gp2, G3, G`` of one design.

    Parameters are those of :func:`simulate_approx`.
    """
    design, rest = as_design("build_blocks", design, args, 2, numbers)
    plant, model = _plants("build_blocks", rest, plant, model)
    kp, ki, lam, chi = design
    model = plant if model is None else model
    design.check_chi(model)
    if predictor not in PREDICTORS:
        raise ValueError(f"predictor must be one of {sorted(PREDICTORS)}, got {predictor!r}")
    if settings is not None and not isinstance(settings, ApproxSettings):
        raise ValueError(f"settings must be an ApproxSettings or None, got {settings!r}")
    s = ApproxSettings() if settings is None else settings
    gc = approx_fopi(kp, ki, lam, s)
    gp1 = approx_lag(model.T, chi, model.K, s)
    g3 = PREDICTORS[predictor](gp1, model, chi, s)
    # With a perfect model this is the very realisation inside G3, so the
    # cancellation G + G3 = Gp1_hat is exact for "consistent".
    g = approx_lag(plant.T, plant.n, plant.K, s)
    return ApproxBlocks(gc, gp1, _gp2(model, chi, s), g3, g)


def closed_loop(blocks: ApproxBlocks) -> control.StateSpace:
    """Closed loop of Fig. 1 with inputs ``(r, d)`` and outputs ``(y, u)``.

    Solved in block form: the only algebraic loop is through the feedthroughs
    of ``Gc``, ``G3`` and ``G``, and ``1 + Dc (D3 + Dg) > 0`` for the positive
    gains allowed, so it is always well posed.
    """
    Ac, Bc, Cc, Dc = _abcd(blocks.Gc)
    A3, B3, C3, D3 = _abcd(blocks.G3)
    Ag, Bg, Cg, Dg = _abcd(blocks.G)
    nc, n3, ng = Ac.shape[0], A3.shape[0], Ag.shape[0]
    # u = Cc xc + Dc (r - y - q), q = C3 x3 + D3 u, y = Cg xg + Dg (u + d):
    # solve for u in terms of x = (xc, x3, xg) and w = (r, d).
    k = 1.0 / (1.0 + Dc * (D3 + Dg))
    u_x = k * np.hstack([Cc, -Dc * C3, -Dc * Cg])
    u_w = k * np.array([[Dc, -Dc * Dg]])
    y_x = Dg * u_x + np.hstack([np.zeros((1, nc + n3)), Cg])
    y_w = Dg * u_w + np.array([[0.0, Dg]])
    q_x = D3 * u_x + np.hstack([np.zeros((1, nc)), C3, np.zeros((1, ng))])
    q_w = D3 * u_w
    e_x = -y_x - q_x
    e_w = np.array([[1.0, 0.0]]) - y_w - q_w
    A = scipy.linalg.block_diag(Ac, A3, Ag)
    A += np.vstack([Bc @ e_x, B3 @ u_x, Bg @ u_x])
    B = np.vstack([Bc @ e_w, B3 @ u_w, Bg @ (u_w + np.array([[0.0, 1.0]]))])
    C = np.vstack([y_x, u_x])
    D = np.vstack([y_w, u_w])
    return control.ss(A, B, C, D, inputs=["r", "d"], outputs=["y", "u"])


def _abcd(sys: control.StateSpace) -> tuple[NDArray, NDArray, NDArray, float]:
    return sys.A, sys.B, sys.C, float(sys.D[0, 0])


def _zoh_and_energy(
    A: NDArray, B: NDArray, Cu: NDArray, Du: NDArray, h: float
) -> tuple[NDArray, NDArray]:
    """One-step map ``z -> M z`` of ``z = (x, w)`` and the energy form ``Q``.

    ``int_0^h u**2 dt = z0' Q z0`` for ``u = Cu x + Du w`` with ``w`` held.
    ``Q`` comes from Van Loan's block exponential on a step small enough for
    it to be accurate, then doubling: ``Q(2h) = Q(h) + E' Q(h) E``, which only
    adds positive semidefinite terms and never forms growing exponentials.
    """
    n, m = B.shape
    Mc = np.zeros((n + m, n + m))
    Mc[:n, :n] = A
    Mc[:n, n:] = B
    H = np.hstack([Cu, Du])
    norm = np.abs(Mc).sum(axis=1).max() * h
    halvings = max(0, math.ceil(math.log2(max(norm, 1e-300) / 0.5)))
    h0 = h / 2**halvings
    big = np.zeros((2 * (n + m), 2 * (n + m)))
    big[: n + m, : n + m] = -Mc.T
    big[: n + m, n + m :] = H.T @ H
    big[n + m :, n + m :] = Mc
    F = scipy.linalg.expm(big * h0)
    E = F[n + m :, n + m :]
    Q = E.T @ F[: n + m, n + m :]
    for _ in range(halvings):
        Q = Q + E.T @ Q @ E
        E = E @ E
    return E, 0.5 * (Q + Q.T)


def _propagate(M: NDArray, z0: NDArray, steps: int) -> NDArray:
    """States ``z_0 .. z_steps`` of ``z_{k+1} = M z_k``, vectorised in blocks.

    With ``P_j = M**j`` for ``j < L``, block ``b`` starts at ``s_b = M**(bL) z_0``
    and holds ``P_j s_b``. The starts are a short sequential chain; all states
    then come from one matrix product ``S P'`` of the stacked starts with the
    stacked powers, instead of one small product per block.
    """
    L = min(_BLOCK, steps + 1)
    n = M.shape[0]
    powers = np.empty((L, n, n))
    powers[0] = np.eye(n)
    for j in range(1, L):
        powers[j] = M @ powers[j - 1]
    ML = M @ powers[-1]
    blocks = -(-(steps + 1) // L)
    starts = np.empty((blocks, n))
    z = z0
    for b in range(blocks):
        starts[b] = z
        z = ML @ z
    out = starts @ powers.reshape(L * n, n).T
    return out.reshape(blocks * L, n)[: steps + 1]


def simulate_approx(
    design: Design | float | None = None,
    *args: float | Plant | None,
    plant: Plant | None = None,
    model: Plant | None = None,
    scenario: Scenario = PAPER_SCENARIO,
    settings: ApproxSettings | None = None,
    predictor: str = "consistent",
    **numbers: float,
) -> ApproxResult:
    """Simulate the rational-approximation loop on ``scenario.time()``.

    Called as ``simulate_approx(design, plant, model, *, scenario=...)`` or
    with the four numbers ``kp, ki, lam, chi`` in place of the design.

    Parameters
    ----------
    design : Design
        The design (or ``kp`` followed by ``ki, lam, chi``); see
        :class:`fosp_utils.models.Design`.
    plant : Plant or None
        Real plant; ``None`` is the paper's ``1/(20 s + 1)**4``.
    model : Plant or None
        Predictor model; ``None`` means a perfect model.
    scenario : Scenario
        Steps, horizon and grid (seconds).
    settings : ApproxSettings or None
        Approximation; ``None`` takes the defaults of :class:`ApproxSettings`.
    predictor : str
        A key of :data:`PREDICTORS`; see the module docstring.

    Returns
    -------
    ApproxResult

    Raises
    ------
    ValueError
        For a bad design, ``chi`` outside ``(0, nm]`` or an unknown predictor,
        and if the rational closed loop is unstable (then no finite metric
        exists).

    Examples
    --------
    >>> res = simulate_approx(1.5, 0.08, 1.2, 0.8)
    >>> round(res.itae, -2), round(res.energy)   # energy is grid-independent
    (227000.0, 7058)
    >>> import numpy as np   # terminal values: Y/R, Y/D, U/R, U/D at s = 0
    >>> (np.real(res.system.dcgain()).round(9) + 0.0).tolist()
    [[1.0, 0.0], [1.0, -1.0]]
    """
    design, rest = as_design("simulate_approx", design, args, 2, numbers)
    plant, model = _plants("simulate_approx", rest, plant, model)
    kp, ki, lam, chi = design
    if not isinstance(scenario, Scenario):
        raise ValueError(f"scenario must be a fosp_utils.Scenario, got {scenario!r}")
    blocks = build_blocks(design, plant=plant, model=model, settings=settings,
                          predictor=predictor)
    sys = closed_loop(blocks)
    if np.max(np.linalg.eigvals(sys.A).real) >= 0.0:
        raise UnstableApproximationError(
            "the rational closed loop is unstable for this design "
            f"(kp={kp}, ki={ki}, lam={lam}, chi={chi}); no finite ITAE or energy"
        )
    A, B, C, D = sys.A, sys.B, sys.C, sys.D
    M, Q = _zoh_and_energy(A, B, C[1:2], D[1:2], scenario.dt)
    t = scenario.time()
    n = A.shape[0]
    Z = np.empty((t.size, n + 2))
    z = np.zeros(n + 2)
    # Inputs are constant between the event indices, so each segment is one
    # homogeneous recursion of the augmented state (x, r, d).
    events = [0, round(scenario.t_r / scenario.dt), round(scenario.t_d / scenario.dt), t.size - 1]
    levels = [(0.0, 0.0), (scenario.r, 0.0), (scenario.r, scenario.d)]
    for (k0, k1), (r, d) in zip(zip(events[:-1], events[1:], strict=True), levels, strict=True):
        if k1 == k0:
            continue
        z = z.copy()
        z[n:] = (r, d)
        seg = _propagate(M, z, k1 - k0)
        Z[k0:k1] = seg[:-1]
        z = seg[-1]
    Z[-1] = z
    Z[-1, n:] = levels[-1]
    H = np.hstack([C, D])
    out = Z @ H.T
    # sum_k z_k' Q z_k as one matrix product and an elementwise sum: a
    # three-operand einsum runs as an unblocked C loop and took 40 % of a call.
    Zk = Z[:-1]
    energy = float(np.sum((Zk @ Q) * Zk))
    return ApproxResult(t, out[:, 0], out[:, 1], scenario.reference(t), energy, blocks, sys,
                        scenario.disturbance(t))


def direct_port_simulate(
    design: Design | float | None = None,
    *args: float | Plant | None,
    plant: Plant | None = None,
    model: Plant | None = None,
    scenario: Scenario = PAPER_SCENARIO,
    dt: float = DIRECT_PORT_DT,
    chunk: float = 100.0,
    **numbers: float,
) -> ApproxResult:
    """The straightforward port of the paper's set-up, for benchmarking its cost.

    Oustaloup filters with FOMCON's defaults (``N = 5``, ``[1e-3, 1e3]`` rad/s)
    in the same exact-integrator structure as :func:`simulate_approx`, simulated
    with :func:`control.forced_response` on the Simulink step ``dt`` (seconds),
    in chunks of ``chunk`` seconds carrying the state (only to bound memory;
    the work is the same). Energy is the trapezoidal rule on that fine grid.

    Returns
    -------
    ApproxResult
        On the fine grid ``0, dt, ..., t_end``.
    """
    design, rest = as_design("direct_port_simulate", design, args, 2, numbers)
    plant, model = _plants("direct_port_simulate", rest, plant, model)
    blocks = build_blocks(design, plant=plant, model=model, settings=DIRECT_PORT_SETTINGS)
    sys = closed_loop(blocks)
    steps = round(scenario.t_end / dt)
    t = np.arange(steps + 1) * dt
    w = np.vstack([scenario.reference(t), scenario.disturbance(t)])
    per = max(1, round(chunk / dt))
    x0 = np.zeros(sys.nstates)
    ys, us = [], []
    for k0 in range(0, steps, per):
        k1 = min(k0 + per, steps)
        resp = control.forced_response(sys, t[k0 : k1 + 1], w[:, k0 : k1 + 1], X0=x0, return_x=True)
        x0 = resp.states[:, -1]
        ys.append(resp.outputs[0, :-1])
        us.append(resp.outputs[1, :-1])
    ys.append(resp.outputs[0, -1:])
    us.append(resp.outputs[1, -1:])
    y, u = np.concatenate(ys), np.concatenate(us)
    energy = float(np.trapezoid(u**2, t))
    return ApproxResult(t, y, u, scenario.reference(t), energy, blocks, sys, w[1])
