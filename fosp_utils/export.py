"""A sampled implementation of the controller and predictor, for a PLC.

:func:`export_design` turns a design ``(kp, ki, lam, chi)`` on a model
``K/(T s + 1)**n`` into three discrete-time blocks, each a gain times a
cascade of second-order sections in ``z**-1``:

* ``Gc``  ~ ``(kp + ki/s)**lam``,
* ``Gp1`` ~ ``K/(T s + 1)**chi``,
* ``Gp2`` ~ ``(T s + 1)**-(n - chi)``,

combined every sample ``k`` as in the paper's Fig. 1:
``u = Gc e``, ``e = r - y - (Gp1 u - Gp2 (Gp1 u))``.

Continuous approximation
------------------------
Each fractional block is first made rational by :mod:`fosp_utils.approx`
(:func:`~fosp_utils.approx.approx_core`): its integer-order part is kept
exact (the integrator of ``Gc``, the ``floor(order)`` lags of ``Gp1`` and
``Gp2``) and only ``(1 + x)**gamma``, ``|gamma| < 1``, is approximated by real
poles and zeros on a band ``[wb, wh]`` rad/s. The default band here is
``[1e-4, pi/dt]``: nothing above the Nyquist frequency can be represented by
the sampled controller anyway, and the fast pairs would only add sections; the
lower edge 1e-4 rad/s is an order of magnitude below the inverse of the
paper's horizon (the approximation module measured < 0.01 % ITAE change from
moving it between 1e-5 and 1e-3).

Discretisation: each first-order factor on its own
---------------------------------------------------
The approximation is a cascade of real first-order factors, and each is
mapped to ``z`` on its own, so every root stays exact to rounding and
:func:`scipy.signal.zpk2sos` only has to pair them (no polynomial of high
degree is ever formed). Two maps are offered:

``"tustin"`` (default)
    ``s = (2/dt)(z - 1)/(z + 1)`` applied to each factor: ``(s - c)/(s - p)``
    keeps its DC gain, ``1/(s - p)`` gets a zero at ``z = -1``, and the
    integrator ``(s + a)/s`` becomes ``(1 + a dt/2)(z - q)/(z - 1)`` with
    ``q = (1 - a dt/2)/(1 + a dt/2)``: the pole stays at ``z = 1`` exactly and
    the integral gain is exactly ``a`` (trapezoidal integration), so the loop
    keeps zero offset under a load step.
``"matched"``
    Matched poles and zeros, ``c -> e^{c dt}``, ``p -> e^{p dt}``, each factor's
    DC gain kept, zeros at infinity to ``z = -1``; the integrator becomes
    ``k (z - e^{-a dt})/(z - 1)`` with ``k = a dt/(1 - e^{-a dt})`` (the exact
    ZOH integral gain).

Why Tustin: both keep the integrator and the DC gains exact; measured
against the exact loop on the paper's plant at dt from 0.05 to 2 s, the
Tustin export was closer in energy and largest output deviation every time,
and in ITAE in all but one case (for kp=0.5, ki=0.02, lam=1.2, chi=0.8, ITAE
+0.068 % against +0.108 % at dt = T/100 = 0.2 s, +0.73 % against +1.15 % at
2 s; for 1.5, 0.08, 1.2, 0.8 at 0.2 s, +0.020 % against +0.018 %). Tustin
folds poles above the Nyquist frequency onto ``z ~ -1``, where they could
ring at half the sample rate; the default band stops at Nyquist, so there
are none, and even with ``wh = 1e3`` rad/s no alternation of ``u`` was seen
(the fast pairs of ``Gp1`` and ``Gp2`` nearly cancel). Exact ZOH of each
whole block was not used: ZOH of a cascade is not the cascade of ZOHs, and
the zeros of a 30-state ZOH equivalent are ill-conditioned to compute. The
integrator is kept as ``Gc``'s *last*, first-order section so the
anti-windup rule below can act on it. The slowest pairs sit within about
``wb dt`` of ``z = 1``: implement the sections in 64-bit floating point
(LREAL), not 32-bit REAL.

Running the sections (transposed direct form II)
------------------------------------------------
A block's input is first multiplied by ``gain`` and then passed through its
sections in order. Section ``[b0, b1, b2, 1, a1, a2]`` with state ``(s1, s2)``
computes ``out = b0 in + s1`` and then updates ``s1 <- b1 in - a1 out + s2``,
``s2 <- b2 in - a2 out``. All states start at 0 (loop at rest).

The algebraic loop
------------------
``Gc`` and, for ``chi < 1``, ``Gp1`` and ``Gp2`` pass their input straight
through (``b0 != 0``), so ``u`` appears on both sides of the combining
equation. Each block's output is affine in its current input:
``out = f + d in``, where ``f`` is the output the block would give for input
0 (its states only) and ``d = gain * prod(b0)``. With ``fc, f1, f2`` and
``dc, d1, d2`` for the three blocks::

    u = (fc + dc (r - y - (1 - d2) f1 + f2)) / (1 + dc d1 (1 - d2))

Then ``u`` is clamped to ``[u_min, u_max]`` (``ua``), the blocks are run once
with their real inputs (``Gp1`` with ``ua``, ``Gp2`` with ``Gp1``'s output,
``Gc`` with ``e = r - y - (v - w)``), which updates their states. The
denominator is ``1 + dc d1 (1 - d2) > 0`` for the positive gains of the class.

Anti-windup (velocity form)
---------------------------
The last section of ``Gc`` is the integrator ``out = b0 in + s1``,
``s1 <- b1 in + out``: it is an accumulator of increments. With limits, its
state is updated with the *applied* value instead, ``s1 <- b1 in + ua``, so
``u`` cannot wind up beyond the limit: the next sample starts from ``ua``
plus the new increment (the incremental "velocity form" of PLC PI blocks,
equivalent to back-calculation with a tracking time of one sample). The
predictor is fed ``ua``, the input the plant really receives. The slow poles
of ``Gc``'s fractional factor still integrate the error during saturation;
the measured effect is reported, not assumed away.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from fosp_utils._validate import check_positive, check_real
from fosp_utils.approx import ApproxSettings, approx_core, approx_lag
from fosp_utils.models import Design, Plant
from fosp_utils.scenario import PAPER_SCENARIO, Scenario
from fosp_utils.store import write_atomic

__all__ = [
    "SOSBlock",
    "ExportedController",
    "SampledResponse",
    "DISCRETISATIONS",
    "export_design",
    "export_settings",
    "simulate_sampled",
    "sampled_scenario",
    "deviation_report",
    "write_json",
    "SCHEMA",
]

SCHEMA = "fosp_utils.export/controller"
SCHEMA_VERSION = 1
DISCRETISATIONS = ("tustin", "matched")
#: Finest controller-independent grid: the plant is simulated at dt/m <= this.
_MAX_GRID = 1.0 / 8.0
#: |y| beyond this means the sampled loop diverges.
_BLOW_UP = 1e9


@dataclass(frozen=True)
class SOSBlock:
    """``gain * prod(sections)`` in ``z**-1``; rows ``[b0, b1, b2, 1, a1, a2]``."""

    sos: NDArray[np.float64]
    gain: float

    @property
    def feedthrough(self) -> float:
        """``d = gain * prod(b0)``: the output's dependence on the current input."""
        return float(self.gain * np.prod(self.sos[:, 0]))

    def response(self, z: NDArray[np.complex128]) -> NDArray[np.complex128]:
        """Frequency response at complex ``z`` (e.g. ``exp(1j w dt)``)."""
        zi = 1.0 / np.asarray(z, dtype=np.complex128)
        h = np.full(zi.shape, self.gain, dtype=np.complex128)
        for b0, b1, b2, _, a1, a2 in self.sos:
            h *= (b0 + b1 * zi + b2 * zi**2) / (1.0 + a1 * zi + a2 * zi**2)
        return h

    def to_json(self) -> dict:
        return {"sos": self.sos.tolist(), "gain": self.gain,
                "state": np.zeros((self.sos.shape[0], 2)).tolist()}


@dataclass(frozen=True)
class ExportedController:
    """The three sampled blocks of one design and how they were made."""

    dt: float
    Gc: SOSBlock
    Gp1: SOSBlock
    Gp2: SOSBlock
    design: Design
    model: Plant
    settings: ApproxSettings
    discretisation: str

    def blocks(self) -> dict[str, SOSBlock]:
        return {"Gc": self.Gc, "Gp1": self.Gp1, "Gp2": self.Gp2}


# --------------------------------------------------------------------------
# Continuous factors -> discrete roots
# --------------------------------------------------------------------------


def _map_factor(c: float | None, p: float, dt: float, method: str) -> tuple[float, float, float]:
    """Discrete (zero, pole, DC gain of ``(z - zero)/(z - pole)`` at z=1) of one factor.

    ``c = None`` is a factor ``1/(s - p)`` (zero at infinity -> ``z = -1``).
    """
    if method == "matched":
        pd = math.exp(p * dt)
        zd = -1.0 if c is None else math.exp(c * dt)
        one_minus_pd = -math.expm1(p * dt)
        one_minus_zd = 2.0 if c is None else -math.expm1(c * dt)
    else:  # tustin: s = (2/dt)(z-1)/(z+1)
        w = 2.0 / dt
        pd = (w + p) / (w - p)
        zd = -1.0 if c is None else (w + c) / (w - c)
        one_minus_pd = -2.0 * p / (w - p)
        one_minus_zd = 2.0 if c is None else -2.0 * c / (w - c)
    return zd, pd, (one_minus_zd / one_minus_pd) if p != 0.0 else math.nan


def _lag_block(T: float, order: float, gain: float, settings: ApproxSettings, dt: float,
               method: str) -> SOSBlock:
    """``gain/(T s + 1)**order`` as sections, DC gain exactly ``gain``."""
    if order <= 0.0:
        return SOSBlock(np.array([[1.0, 0.0, 0.0, 1.0, 0.0, 0.0]]), 1.0)
    m = math.floor(order)
    f = order - m
    zeros, poles, dc = [], [], 1.0
    if f > 0.0:
        core = approx_core(-f, T * settings.wb, T * settings.wh, settings)
        for zc, pc in zip(core.zeros, core.poles, strict=True):
            zd, pd, g = _map_factor(-zc / T, -pc / T, dt, method)
            zeros.append(zd)
            poles.append(pd)
            dc *= g
    for _ in range(m):
        zd, pd, g = _map_factor(None, -1.0 / T, dt, method)
        zeros.append(zd)
        poles.append(pd)
        dc *= g
    # Every normalised factor (core pair or 1/(T s + 1)) is 1 at s = 0, so the
    # block's DC gain is met exactly by dividing by the mapped factors' DC.
    import scipy.signal  # imported here: it is a second or so of the package's import time

    sos = scipy.signal.zpk2sos(np.array(zeros), np.array(poles), 1.0)
    return SOSBlock(sos, gain / dc)


def _fopi_block(kp: float, ki: float, lam: float, settings: ApproxSettings, dt: float,
                method: str) -> SOSBlock:
    """``(kp + ki/s)**lam`` as sections; the integrator is the last, first-order one."""
    a = ki / kp
    core = approx_core(lam - 1.0, a / settings.wh, a / settings.wb, settings)
    zeros, poles, gain = [], [], kp**lam
    for zc, pc in zip(core.zeros, core.poles, strict=True):
        # (1 + a/(s w)) = (s + a/w)/s: equal counts, the s cancel; DC ratio of
        # (s + a/z)/(s + a/p) is p/z, matched by ``g``.
        zd, pd, g = _map_factor(-a / zc, -a / pc, dt, method)
        zeros.append(zd)
        poles.append(pd)
        gain *= (pc / zc) / g
    # The integrator (s + a)/s: pole at z = 1, integral gain a met exactly.
    if method == "matched":
        zi = math.exp(-a * dt)
        ki_d = a * dt / -math.expm1(-a * dt)
    else:
        zi = (1.0 - a * dt / 2.0) / (1.0 + a * dt / 2.0)
        ki_d = 1.0 + a * dt / 2.0
    gain *= ki_d
    integ = np.array([[1.0, -zi, 0.0, 1.0, -1.0, 0.0]])
    if zeros:
        import scipy.signal

        sos = np.vstack([scipy.signal.zpk2sos(np.array(zeros), np.array(poles), 1.0), integ])
    else:
        sos = integ
    return SOSBlock(sos, float(gain))


def export_settings(dt: float, wb: float = 1e-4, wh: float | None = None,
                    method: str = "fit", order: int | None = None) -> ApproxSettings:
    """Approximation settings for a controller sampled at ``dt`` (band ``[1e-4, pi/dt]``)."""
    dt = check_positive("dt", dt)
    return ApproxSettings(method=method, wb=wb, wh=math.pi / dt if wh is None else wh, order=order)


def export_design(kp: float, ki: float, lam: float, chi: float, model: Plant, dt: float,
                  settings: ApproxSettings | None = None,
                  discretisation: str = "tustin") -> ExportedController:
    """Discrete-time ``Gc``, ``Gp1``, ``Gp2`` of one design at sample time ``dt``.

    Parameters
    ----------
    kp, ki, lam, chi : float
        The design (``0 < lam < 2``, ``0 < chi <= model.n``).
    model : Plant
        The predictor's model ``K/(T s + 1)**n``.
    dt : float
        Sample time in seconds, > 0.
    settings : ApproxSettings or None
        Continuous approximation; ``None`` is :func:`export_settings` ``(dt)``.
    discretisation : str
        ``"tustin"`` (default) or ``"matched"``; see the module docstring.

    Returns
    -------
    ExportedController
    """
    design = Design(kp, ki, lam, chi)
    design.check_chi(model)
    dt = check_positive("dt", dt)
    if discretisation not in DISCRETISATIONS:
        raise ValueError(f"discretisation must be one of {list(DISCRETISATIONS)}, "
                         f"got {discretisation!r}")
    s = export_settings(dt) if settings is None else settings
    gc = _fopi_block(design.kp, design.ki, design.lam, s, dt, discretisation)
    gp1 = _lag_block(model.T, design.chi, model.K, s, dt, discretisation)
    gp2 = _lag_block(model.T, model.n - design.chi, 1.0, s, dt, discretisation)
    return ExportedController(dt, gc, gp1, gp2, design, model, s, discretisation)


# --------------------------------------------------------------------------
# The sampled loop
# --------------------------------------------------------------------------


class _Chain:
    """Runs one SOSBlock in transposed direct form II (the documented recipe)."""

    def __init__(self, block: SOSBlock) -> None:
        self.sos = block.sos
        self.g = block.gain
        self.s = np.zeros((block.sos.shape[0], 2))
        self.d = block.feedthrough

    def free(self) -> float:
        x = 0.0
        for (b0, *_), (s1, _s2) in zip(self.sos, self.s, strict=True):
            x = b0 * x + s1
        return x

    def step(self, inp: float) -> tuple[float, float]:
        """Run with input ``inp``; return (output, input of the last section)."""
        x = self.g * inp
        last_in = x
        for i, (b0, b1, b2, _, a1, a2) in enumerate(self.sos):
            s1, s2 = self.s[i]
            last_in = x
            out = b0 * x + s1
            self.s[i, 0] = b1 * x - a1 * out + s2
            self.s[i, 1] = b2 * x - a2 * out
            x = out
        return x, last_in

    def track(self, last_in: float, applied: float) -> None:
        """Velocity-form anti-windup on the last (integrator) section."""
        b1 = self.sos[-1, 1]
        self.s[-1, 0] = b1 * last_in + applied


@dataclass(frozen=True)
class SampledResponse:
    """Sampled loop on the fine grid ``t`` (seconds).

    ``u`` is the applied (clamped) plant input, held between controller
    samples; ``u_ctrl`` the controller's unclamped output. ``energy`` is
    ``int ua**2 dt`` (exact for the held input); ``itae`` is trapezoidal on
    ``t``.
    """

    t: NDArray[np.float64]
    y: NDArray[np.float64]
    u: NDArray[np.float64]
    u_ctrl: NDArray[np.float64]
    itae: float
    energy: float
    saturated: float = 0.0
    extra: dict = field(default_factory=dict)


def sampled_scenario(dt: float, scenario: Scenario = PAPER_SCENARIO) -> Scenario:
    """The scenario on the plant grid ``dt/m``, ``m = ceil(8 dt)`` (at most 1/8 s)."""
    dt = check_positive("dt", dt)
    m = max(1, math.ceil(dt / _MAX_GRID - 1e-9))
    try:
        return Scenario(scenario.t_r, scenario.r, scenario.t_d, scenario.d, scenario.t_end, dt / m)
    except ValueError as e:
        raise ValueError(f"dt = {dt}: the scenario's step times and horizon must be multiples "
                         f"of dt/{m} = {dt / m} (the plant's simulation grid): {e}") from e


def simulate_sampled(ctrl: ExportedController, plant: Plant | None = None,
                     scenario: Scenario = PAPER_SCENARIO, u_min: float = -math.inf,
                     u_max: float = math.inf, anti_windup: bool = True) -> SampledResponse:
    """Simulate the exported controller on a continuous plant with a ZOH input.

    Parameters
    ----------
    ctrl : ExportedController
    plant : Plant or None
        The real plant; ``None`` is the controller's model. It is simulated by
        the exact ZOH of :func:`fosp_utils.approx.approx_lag` (exact for an
        integer order) on the grid of :func:`sampled_scenario`.
    scenario : Scenario
        Set point (read by the controller at its samples) and input
        disturbance (physical: it steps at ``t_d``).
    u_min, u_max : float
        Actuator limits on the controller output; the disturbance is added
        after the actuator.
    anti_windup : bool
        Apply the velocity-form rule of the module docstring (default). False
        only clamps the plant input, to measure what the rule buys.

    Returns
    -------
    SampledResponse
    """
    plant = ctrl.model if plant is None else plant
    u_min, u_max = float(u_min), float(u_max)
    if not u_min < u_max:
        raise ValueError(f"u_min must be < u_max, got {u_min} and {u_max}")
    sc = sampled_scenario(ctrl.dt, scenario)
    h = sc.dt
    m = round(ctrl.dt / h)
    gs = approx_lag(plant.T, plant.n, plant.K, ApproxSettings())
    A, B, C, D = gs.A, gs.B, gs.C, float(gs.D[0, 0])
    nx = A.shape[0]
    big = np.zeros((nx + 1, nx + 1))
    big[:nx, :nx] = A * h
    big[:nx, nx:] = B * h
    import scipy.linalg  # scipy on first use: see the package docstring

    E = scipy.linalg.expm(big)
    Ad, Bd = E[:nx, :nx], E[:nx, nx]
    Cv = C[0]
    t = sc.time()
    r_all = sc.reference(t)
    d_all = sc.disturbance(t)
    gc, g1, g2 = _Chain(ctrl.Gc), _Chain(ctrl.Gp1), _Chain(ctrl.Gp2)
    dc, d1, d2 = gc.d, g1.d, g2.d
    den = 1.0 + dc * d1 * (1.0 - d2)
    x = np.zeros(nx)
    ua = 0.0
    uc = 0.0
    ys = np.empty(t.size)
    us = np.empty(t.size)
    ucs = np.empty(t.size)
    limited = math.isfinite(u_min) or math.isfinite(u_max)
    n_sat = 0
    n_samples = 0
    for i in range(t.size):
        if i % m == 0:
            n_samples += 1
            y_meas = float(Cv @ x) + D * (ua + d_all[i])
            r = r_all[i]
            fc, f1, f2 = gc.free(), g1.free(), g2.free()
            uc = (fc + dc * (r - y_meas - (1.0 - d2) * f1 + f2)) / den
            ua = min(max(uc, u_min), u_max)
            n_sat += ua != uc
            v, _ = g1.step(ua)
            w, _ = g2.step(v)
            _, last_in = gc.step(r - y_meas - (v - w))
            if limited and anti_windup:
                gc.track(last_in, ua)
        ys[i] = float(Cv @ x) + D * (ua + d_all[i])
        us[i] = ua
        ucs[i] = uc
        if not abs(ys[i]) < _BLOW_UP:  # an unstable sampled loop: stop before overflow
            ys[i:] = us[i:] = ucs[i:] = np.nan
            break
        x = Ad @ x + Bd * (ua + d_all[i])
    if np.isnan(ys[-1]):
        return SampledResponse(t, ys, us, ucs, math.inf, math.inf, n_sat / n_samples)
    itae = float(np.trapezoid(t * np.abs(r_all - ys), t))
    energy = float(h * np.sum(us[:-1] ** 2))
    return SampledResponse(t, ys, us, ucs, itae, energy, n_sat / n_samples)


def deviation_report(ctrl: ExportedController, plant: Plant | None = None,
                     scenario: Scenario = PAPER_SCENARIO, u_min: float = -math.inf,
                     u_max: float = math.inf) -> dict:
    """Sampled loop against the exact irrational loop (:func:`fosp_utils.simulate`).

    Returns a dict with ``"exact"``, ``"sampled"`` (no limits) and, when a
    limit is finite, ``"limited"``: each ``{"itae", "energy"}``, the sampled
    ones with ``"max_abs_dy"`` (largest ``|y_sampled - y_exact|`` on the plant
    grid) and ``"itae_rel"``, ``"energy_rel"`` (relative to exact);
    ``"limited_without_anti_windup"`` is the same clamped loop without the
    anti-windup rule, for comparison. ``"grid"`` is the plant's simulation step.
    """
    from fosp_utils.simulate import simulate

    plant = ctrl.model if plant is None else plant
    sc = sampled_scenario(ctrl.dt, scenario)
    des = ctrl.design
    exact = simulate(des.kp, des.ki, des.lam, des.chi, plant=plant, model=ctrl.model,
                     method="exact", scenario=sc)
    if not exact.stable:
        raise ValueError("the design is unstable on this plant (exact loop); nothing to export")
    out = {"exact": {"itae": float(exact.itae), "energy": float(exact.energy)},
           "grid": sc.dt}

    def compare(res: SampledResponse) -> dict:
        return {
            "itae": res.itae, "energy": res.energy,
            "itae_rel": res.itae / exact.itae - 1.0,
            "energy_rel": res.energy / exact.energy - 1.0,
            "max_abs_dy": float(np.max(np.abs(res.y - exact.y))),
        }

    free = simulate_sampled(ctrl, plant, scenario)
    if not math.isfinite(free.itae):
        raise ValueError(f"the sampled loop is unstable at dt = {ctrl.dt}; choose a smaller dt")
    out["sampled"] = compare(free)
    if math.isfinite(u_min) or math.isfinite(u_max):
        lim = simulate_sampled(ctrl, plant, scenario, u_min, u_max)
        out["limited"] = {**compare(lim), "u_min": _num(u_min), "u_max": _num(u_max),
                          "saturated_fraction": lim.saturated}
        raw = simulate_sampled(ctrl, plant, scenario, u_min, u_max, anti_windup=False)
        out["limited_without_anti_windup"] = {**compare(raw),
                                              "saturated_fraction": raw.saturated}
    return out


def _num(v: float) -> float | str:
    return v if math.isfinite(v) else ("inf" if v > 0 else "-inf")


def controller_document(ctrl: ExportedController, report: dict | None = None,
                        scenario: Scenario = PAPER_SCENARIO, u_min: float = -math.inf,
                        u_max: float = math.inf) -> dict:
    """The JSON document of the README's export schema."""
    des, mod, s = ctrl.design, ctrl.model, ctrl.settings
    return {
        "schema": SCHEMA,
        "version": SCHEMA_VERSION,
        "dt": ctrl.dt,
        "blocks": {k: b.to_json() for k, b in ctrl.blocks().items()},
        "form": ("transposed direct form II: x = gain*input; for each section "
                 "[b0,b1,b2,1,a1,a2] with state [s1,s2]: out = b0*x + s1; "
                 "s1 = b1*x - a1*out + s2; s2 = b2*x - a2*out; x = out"),
        "loop": {
            "equation": "u = Gc*e, e = r - y - (Gp1*u - Gp2*(Gp1*u))",
            "feedthrough": {k: b.feedthrough for k, b in ctrl.blocks().items()},
            "algebraic_loop": ("f = block output for input 0 (states only), d = gain*prod(b0); "
                               "u = (fc + dc*(r - y - (1 - d2)*f1 + f2)) / (1 + dc*d1*(1 - d2)); "
                               "ua = clamp(u, u_min, u_max); v = Gp1(ua); w = Gp2(v); "
                               "Gc(r - y - (v - w))"),
            "anti_windup": ("velocity form: after running Gc, set the last section's s1 = "
                            "b1*(its input) + ua"),
            "u_min": _num(float(u_min)), "u_max": _num(float(u_max)),
        },
        "design": {"kp": des.kp, "ki": des.ki, "lam": des.lam, "chi": des.chi},
        "model": {"K": mod.K, "T": mod.T, "n": mod.n},
        "approximation": {"method": s.method, "wb": s.wb, "wh": s.wh, "order": s.order},
        "discretisation": ctrl.discretisation,
        "scenario": {"t_r": scenario.t_r, "r": scenario.r, "t_d": scenario.t_d,
                     "d": scenario.d, "t_end": scenario.t_end},
        "deviation": report,
    }


def write_json(path: str | os.PathLike[str], doc: dict) -> None:
    """Write ``doc`` as strict JSON, atomically (:func:`fosp_utils.store.write_atomic`)."""
    write_atomic(path, (json.dumps(doc, indent=1, allow_nan=False) + "\n").encode("utf-8"))


def _check_limits(u_min: float, u_max: float) -> tuple[float, float]:
    lo = -math.inf if u_min is None else float(u_min)
    hi = math.inf if u_max is None else float(u_max)
    if math.isnan(lo) or math.isnan(hi) or not lo < hi:
        raise ValueError(f"--u-min must be < --u-max, got {lo} and {hi}")
    if math.isfinite(lo):
        check_real("u_min", lo)
    return lo, hi
