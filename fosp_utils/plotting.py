"""The book's plotting vocabulary: one style, one colour scale for chi, a few primitives.

Every chapter draws the same concept the same way:

* :func:`use_book_style` is the one style call a chapter makes;
* :func:`chi_color` maps the predictor order chi in [0.2, 1.8] to a fixed
  colour (blues below 1, black at 1, reds above 1), so a chi has one colour in
  every figure of the book;
* :func:`plot_setpoint`, :func:`plot_exact`, :func:`plot_approx` and
  :func:`plot_control` draw the set point, an exact response, an approximate
  (rational) response and a control signal;
* :func:`plot_bode` draws a frequency response as magnitude and phase;
* :func:`plot_pareto_front` and :func:`plot_pareto_fronts` draw Pareto fronts
  per chi, with J1 scaled as in the paper (J1/100);
* :class:`BlockDiagram` and the three ``draw_*`` functions draw the block
  diagrams of the paper's Fig. 1-3 with matplotlib patches.

Every plotting function takes ``ax=None`` (meaning the current axes), returns
the artists it drew, and never calls ``plt.show()``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import control
import matplotlib as mpl
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.colors import LinearSegmentedColormap, Normalize
from numpy.typing import ArrayLike

from fosp_utils._validate import check_real
from fosp_utils.experiment import PAPER_CHIS

__all__ = [
    "BOOK_RC",
    "use_book_style",
    "CHI_VALUES",
    "CHI_NORM",
    "CHI_CMAP",
    "chi_color",
    "chi_label",
    "chi_colorbar",
    "SETPOINT_STYLE",
    "EXACT_STYLE",
    "APPROX_STYLE",
    "CONTROL_STYLE",
    "plot_setpoint",
    "plot_exact",
    "plot_approx",
    "plot_control",
    "plot_bode",
    "plot_pareto_front",
    "plot_pareto_fronts",
    "BlockDiagram",
    "draw_fosp_structure",
    "draw_smith_predictor",
    "draw_equivalent_structure",
]

#: rcParams of every figure in the book.
BOOK_RC: dict[str, object] = {
    "figure.figsize": (7.0, 3.6),
    "figure.dpi": 100,
    "savefig.dpi": 150,
    "figure.constrained_layout.use": True,
    "font.size": 10,
    "axes.titlesize": 10,
    "axes.labelsize": 10,
    "axes.grid": True,
    "grid.alpha": 0.35,
    "grid.linewidth": 0.6,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "legend.fontsize": 8.5,
    "legend.frameon": False,
    "lines.linewidth": 1.6,
    "mathtext.fontset": "dejavusans",
    "image.cmap": "viridis",
}


def use_book_style() -> None:
    """Apply the book's matplotlib style (:data:`BOOK_RC`); call once per chapter."""
    mpl.rcParams.update(BOOK_RC)


# --------------------------------------------------------------------------
# chi colour scale
# --------------------------------------------------------------------------

#: The paper's nine predictor orders: the package's one chi grid,
#: :data:`fosp_utils.experiment.PAPER_CHIS`, under the name the figures use.
CHI_VALUES: tuple[float, ...] = PAPER_CHIS
#: Normalisation of the chi colour scale: 0.2 -> 0, 1.0 -> 0.5, 1.8 -> 1.
CHI_NORM = Normalize(vmin=min(CHI_VALUES), vmax=max(CHI_VALUES))
#: Diverging scale with a black centre at chi = 1 (the integer-order predictor).
CHI_CMAP = LinearSegmentedColormap.from_list(
    "fosp_chi", ["#08519c", "#6baed6", "#222222", "#fd8d3c", "#a50f15"], N=257
)  # an odd N puts a lookup-table entry exactly on chi = 1


def chi_color(chi: float) -> tuple[float, float, float, float]:
    """Fixed RGBA colour of the predictor order ``chi``.

    Parameters
    ----------
    chi : float
        Predictor order; values outside [0.2, 1.8] are clipped to the ends of
        the scale.

    Returns
    -------
    tuple of 4 floats
        RGBA in [0, 1].

    Examples
    --------
    >>> chi_color(1.0) == chi_color(1.0 + 1e-12)
    True
    >>> [round(c, 3) for c in chi_color(1.0)]
    [0.133, 0.133, 0.133, 1.0]
    """
    chi = check_real("chi", chi)
    x = float(np.clip(CHI_NORM(chi), 0.0, 1.0))
    return tuple(float(c) for c in CHI_CMAP(x))


def chi_label(chi: float) -> str:
    """Legend label of a predictor order, e.g. ``'χ = 0.8'``."""
    return f"χ = {check_real('chi', chi):.1f}"


def chi_colorbar(ax: Axes | Sequence[Axes] | None = None, **kwargs):
    """Attach a colour bar of the chi scale beside ``ax`` (one Axes or several).

    Returns
    -------
    matplotlib.colorbar.Colorbar
    """
    ax = plt.gca() if ax is None else ax
    fig = ax.figure if isinstance(ax, Axes) else np.ravel(ax)[0].figure
    mappable = mpl.cm.ScalarMappable(norm=CHI_NORM, cmap=CHI_CMAP)
    kwargs.setdefault("label", "χ")
    kwargs.setdefault("ticks", CHI_VALUES)
    return fig.colorbar(mappable, ax=ax, **kwargs)


# --------------------------------------------------------------------------
# time responses
# --------------------------------------------------------------------------

#: Line styles of the four kinds of time signal.
SETPOINT_STYLE: dict[str, object] = {
    "color": "0.45", "linestyle": (0, (4, 2)), "linewidth": 1.1,
    "drawstyle": "steps-post", "label": "set point",
}
EXACT_STYLE: dict[str, object] = {"color": "#222222", "linestyle": "-", "linewidth": 1.6,
                                  "label": "exact"}
APPROX_STYLE: dict[str, object] = {"color": "#d95f02", "linestyle": (0, (5, 1.5)),
                                   "linewidth": 1.4, "label": "approximate"}
CONTROL_STYLE: dict[str, object] = {"color": "#1b7837", "linestyle": "-", "linewidth": 1.2,
                                    "label": "control signal u"}


def _line(ax: Axes | None, t: ArrayLike, v: ArrayLike, style: Mapping, kwargs: Mapping):
    ax = plt.gca() if ax is None else ax
    t = np.asarray(t, dtype=float)
    v = np.asarray(v, dtype=float)
    if t.shape != v.shape or t.ndim != 1:
        raise ValueError(
            f"t and the signal must be 1-D arrays of one shape, got {t.shape} and {v.shape}"
        )
    (line,) = ax.plot(t, v, **{**style, **kwargs})
    return line


def plot_setpoint(t: ArrayLike, r: ArrayLike, ax: Axes | None = None, **kwargs):
    """Draw a set point r(t) as a grey dashed staircase. Returns the Line2D."""
    return _line(ax, t, r, SETPOINT_STYLE, kwargs)


def plot_exact(t: ArrayLike, y: ArrayLike, ax: Axes | None = None, **kwargs):
    """Draw an exact (non-approximated) response as a solid line. Returns the Line2D.

    Pass ``color=chi_color(chi)`` and ``label=chi_label(chi)`` when several
    designs share an axis.
    """
    return _line(ax, t, y, EXACT_STYLE, kwargs)


def plot_approx(t: ArrayLike, y: ArrayLike, ax: Axes | None = None, **kwargs):
    """Draw a response of a rational approximation as a dashed line. Returns the Line2D."""
    return _line(ax, t, y, APPROX_STYLE, kwargs)


def plot_control(t: ArrayLike, u: ArrayLike, ax: Axes | None = None, **kwargs):
    """Draw a control signal u(t) as a thin solid line. Returns the Line2D."""
    return _line(ax, t, u, CONTROL_STYLE, kwargs)


# --------------------------------------------------------------------------
# frequency responses
# --------------------------------------------------------------------------


def plot_bode(
    w: ArrayLike | control.FrequencyResponseData,
    H: ArrayLike | None = None,
    axes: Sequence[Axes] | None = None,
    **kwargs,
):
    """Draw a frequency response as magnitude (dB) and phase (degrees) over w (rad/s).

    For a loop, ``control.bode_plot(fosp_utils.loop_frd(design))`` works as
    well. This helper stays because the book overlays many block responses
    (``Gp1`` and ``Gp2`` for each chi) on shared axes in its own style, which
    ``control.bode_plot`` would restyle on each call (titles, grids, units).

    Parameters
    ----------
    w : array_like or control.FrequencyResponseData
        Frequencies in rad/s, > 0, increasing; or a SISO frequency response
        (then ``H`` is omitted).
    H : array_like of complex
        Frequency response at ``s = j w``.
    axes : pair of Axes or None
        ``(magnitude_axes, phase_axes)``; ``None`` makes a new figure with two
        stacked axes sharing the frequency axis.
    **kwargs
        Passed to both ``semilogx`` calls (``color``, ``label``, ...).

    Returns
    -------
    (Line2D, Line2D)
        The magnitude and phase lines. The phase is unwrapped.
    """
    if isinstance(w, control.FrequencyResponseData):
        if H is not None or w.ninputs != 1 or w.noutputs != 1:
            raise ValueError("pass a SISO FrequencyResponseData alone, without H")
        w, H = w.omega, w.frdata[0, 0]
    w = np.asarray(w, dtype=float)
    H = np.asarray(H, dtype=complex)
    if w.shape != H.shape or w.ndim != 1:
        raise ValueError(f"w and H must be 1-D arrays of one shape, got {w.shape} and {H.shape}")
    if np.any(w <= 0):
        raise ValueError("w must be > 0 (rad/s) for a logarithmic frequency axis")
    if axes is None:
        _, axes = plt.subplots(2, 1, sharex=True)
    ax_mag, ax_ph = axes
    (mag,) = ax_mag.semilogx(w, 20.0 * np.log10(np.abs(H)), **kwargs)
    (ph,) = ax_ph.semilogx(w, np.degrees(np.unwrap(np.angle(H))), **kwargs)
    ax_mag.set_ylabel("magnitude (dB)")
    ax_ph.set_ylabel("phase (deg)")
    ax_ph.set_xlabel("ω (rad/s)")
    return mag, ph


# --------------------------------------------------------------------------
# Pareto fronts
# --------------------------------------------------------------------------


def plot_pareto_front(
    j1: ArrayLike,
    j2: ArrayLike,
    chi: float,
    ax: Axes | None = None,
    j1_scale: float = 0.01,
    connect: bool = True,
    **kwargs,
):
    """Draw one Pareto front (J1, J2) in the colour of its chi.

    Parameters
    ----------
    j1, j2 : array_like
        Objective values: ITAE in s^2 and control energy (paper, Eq. 10-11).
    chi : float
        Predictor order of the front; fixes colour and label.
    ax : Axes or None
    j1_scale : float
        Factor applied to J1 before plotting; the paper plots J1/100 (default).
    connect : bool
        Join the points in order of increasing J1 with a thin line.
    **kwargs
        Passed to the marker ``plot`` call.

    Returns
    -------
    list of Line2D
        The markers, then the connecting line if drawn.
    """
    ax = plt.gca() if ax is None else ax
    j1 = np.asarray(j1, dtype=float).ravel()
    j2 = np.asarray(j2, dtype=float).ravel()
    if j1.shape != j2.shape:
        raise ValueError(f"j1 and j2 must have one shape, got {j1.shape} and {j2.shape}")
    order = np.argsort(j1, kind="stable")
    x, y = j1[order] * j1_scale, j2[order]
    color = chi_color(chi)
    style = {"color": color, "marker": "o", "markersize": 4, "linestyle": "none",
             "label": chi_label(chi), **kwargs}
    artists = list(ax.plot(x, y, **style))
    if connect and x.size > 1:
        artists += ax.plot(x, y, color=style["color"], linewidth=0.7, alpha=0.6)
    return artists


def plot_pareto_fronts(
    fronts: Mapping[float, tuple[ArrayLike, ArrayLike]],
    ax: Axes | None = None,
    j1_scale: float = 0.01,
    legend: bool = True,
    **kwargs,
):
    """Draw several Pareto fronts, one per chi, in increasing chi.

    Parameters
    ----------
    fronts : mapping chi -> (J1, J2)
    ax, j1_scale, **kwargs
        As in :func:`plot_pareto_front`.
    legend : bool
        Add a legend with one entry per chi.

    Returns
    -------
    dict
        chi -> list of artists.
    """
    ax = plt.gca() if ax is None else ax
    drawn = {
        chi: plot_pareto_front(*fronts[chi], chi, ax=ax, j1_scale=j1_scale, **kwargs)
        for chi in sorted(fronts)
    }
    xlabel = "J1 = ITAE" if j1_scale == 1 else f"J1 = ITAE × {j1_scale:g}"
    ax.set_xlabel(xlabel + " (s²)")
    ax.set_ylabel("J2 = energy of u")
    if legend:
        ax.legend(handles=[a[0] for a in drawn.values()], ncols=1)
    return drawn


# --------------------------------------------------------------------------
# block diagrams
# --------------------------------------------------------------------------

_SIDES = {"w": (-1, 0), "e": (1, 0), "n": (0, 1), "s": (0, -1)}


@dataclass
class BlockDiagram:
    """A small block-diagram canvas on a matplotlib axis (data units, equal aspect).

    Elements are named, so wires can be attached to their sides: ``'w'``,
    ``'e'``, ``'n'`` and ``'s'`` (west, east, north, south). Every method
    returns the artists it added and appends them to :attr:`artists`.

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> import matplotlib.pyplot as plt
    >>> fig, ax = plt.subplots()
    >>> d = BlockDiagram(ax)
    >>> _ = d.summer("e", (1, 0)); _ = d.block("C", (2.5, 0), "$C(s)$")
    >>> _ = d.wire([d.port("e", "e"), d.port("C", "w")])
    >>> len(d.artists) > 3
    True
    >>> plt.close(fig)
    """

    ax: Axes
    fontsize: float = 11.0
    artists: list = field(default_factory=list)
    _shapes: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.ax.set_aspect("equal")
        self.ax.set_axis_off()

    def _add(self, *artists):
        self.artists.extend(artists)
        return list(artists)

    def block(self, name: str, xy: tuple[float, float], text: str,
              width: float = 1.1, height: float = 0.6, **kwargs):
        """A rectangular block centred at ``xy`` with a (mathtext) label."""
        x, y = xy
        style = {"boxstyle": "round,pad=0.02,rounding_size=0.06", "facecolor": "#f4f1e8",
                 "edgecolor": "#222222", "linewidth": 1.2, **kwargs}
        patch = mpl.patches.FancyBboxPatch((x - width / 2, y - height / 2), width, height,
                                           **style)
        self.ax.add_patch(patch)
        label = self.ax.text(x, y, text, ha="center", va="center", fontsize=self.fontsize)
        self._shapes[name] = ("box", x, y, width / 2, height / 2)
        return self._add(patch, label)

    def summer(self, name: str, xy: tuple[float, float], radius: float = 0.16,
               signs: Mapping[str, str] | None = None):
        """A summing junction; ``signs`` maps a side (``'w'``, ``'n'``, ...) to ``'+'``/``'−'``."""
        x, y = xy
        circle = mpl.patches.Circle((x, y), radius, facecolor="white", edgecolor="#222222",
                                    linewidth=1.2)
        self.ax.add_patch(circle)
        self._shapes[name] = ("circle", x, y, radius, radius)
        out = self._add(circle)
        for side, sign in (signs or {}).items():
            dx, dy = _SIDES[side]
            # the sign sits just outside the circle, beside the incoming wire
            sx = x + dx * 1.9 * radius + (0.16 if dx == 0 else 0.0)
            sy = y + dy * 1.9 * radius + (0.16 if dy == 0 else 0.0)
            out += self._add(self.ax.text(sx, sy, sign, ha="center", va="center",
                                          fontsize=self.fontsize - 1))
        return out

    def port(self, name: str, side: str) -> tuple[float, float]:
        """Coordinates of the midpoint of a side of a named element."""
        if name not in self._shapes:
            raise ValueError(f"name must be an element of the diagram, got {name!r}")
        if side not in _SIDES:
            raise ValueError(f"side must be one of {sorted(_SIDES)}, got {side!r}")
        _, x, y, hw, hh = self._shapes[name]
        dx, dy = _SIDES[side]
        return (x + dx * hw, y + dy * hh)

    def node(self, xy: tuple[float, float], radius: float = 0.045):
        """A filled dot marking a branch point."""
        dot = mpl.patches.Circle(xy, radius, facecolor="#222222", edgecolor="none")
        self.ax.add_patch(dot)
        return self._add(dot)

    def wire(self, points: Sequence[tuple[float, float]], arrow: bool = True,
             label: str | None = None, label_at: int = 0, label_offset=(0.0, 0.13),
             **kwargs):
        """A polyline through ``points``, with an arrowhead on its last segment.

        ``label`` is written near the midpoint of segment ``label_at``.
        """
        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2:
            raise ValueError("points must be a sequence of at least two (x, y) pairs")
        color = kwargs.pop("color", "#222222")
        out = []
        if len(pts) > 2:
            out += self.ax.plot(pts[:-1, 0], pts[:-1, 1], color=color, linewidth=1.1,
                                solid_capstyle="butt", **kwargs)
        style = "-|>" if arrow else "-"
        out.append(self.ax.annotate(
            "", xy=tuple(pts[-1]), xytext=tuple(pts[-2]),
            arrowprops={"arrowstyle": style, "color": color, "linewidth": 1.1,
                        "shrinkA": 0, "shrinkB": 0, "mutation_scale": 11},
        ))
        if label is not None:
            (x0, y0), (x1, y1) = pts[label_at], pts[label_at + 1]
            out.append(self.ax.text((x0 + x1) / 2 + label_offset[0],
                                    (y0 + y1) / 2 + label_offset[1], label,
                                    ha="center", va="bottom", fontsize=self.fontsize - 1))
        return self._add(*out)

    def text(self, xy: tuple[float, float], s: str, **kwargs):
        """Free text (signal names, captions inside the drawing)."""
        kwargs.setdefault("ha", "center")
        kwargs.setdefault("va", "center")
        kwargs.setdefault("fontsize", self.fontsize - 1)
        return self._add(self.ax.text(*xy, s, **kwargs))

    def frame(self, xy0: tuple[float, float], xy1: tuple[float, float], label: str = ""):
        """A dashed rectangle from corner ``xy0`` to ``xy1``, labelled at its lower left."""
        (x0, y0), (x1, y1) = xy0, xy1
        rect = mpl.patches.Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False,
                                     linestyle=(0, (4, 3)), edgecolor="0.4", linewidth=1.0)
        self.ax.add_patch(rect)
        out = self._add(rect)
        if label:
            out += self.text((x0 + 0.08, y0 + 0.1), label, ha="left", va="bottom",
                             color="0.3", fontsize=self.fontsize - 2)
        return out

    def fit(self, margin: float = 0.25) -> None:
        """Set the axis limits to the drawn elements plus a margin."""
        self.ax.relim()
        self.ax.autoscale_view()
        xs, ys = [], []
        for _, x, y, hw, hh in self._shapes.values():
            xs += [x - hw, x + hw]
            ys += [y - hh, y + hh]
        for artist in self.artists:
            if isinstance(artist, mpl.lines.Line2D):
                xs += list(artist.get_xdata())
                ys += list(artist.get_ydata())
            elif isinstance(artist, mpl.text.Annotation):
                for p in (artist.xy, artist.xyann):
                    xs.append(p[0])
                    ys.append(p[1])
        self.ax.set_xlim(min(xs) - margin, max(xs) + margin)
        self.ax.set_ylim(min(ys) - margin, max(ys) + margin)


def _predictor_loop(ax: Axes | None, labels: Mapping[str, str], frame_label: str):
    """The topology shared by Fig. 1 and Fig. 2: a loop with a two-block predictor."""
    ax = plt.gca() if ax is None else ax
    d = BlockDiagram(ax)
    y_pred, y_sum3, y_ret, y_fb = -1.3, -2.2, -2.85, -3.45
    # main row: r -> S1 -> S2 -> controller -> u -> Sd -> plant -> y
    d.summer("s1", (1.0, 0.0), signs={"w": "+", "s": "−"})
    d.summer("s2", (2.0, 0.0), signs={"w": "+", "s": "−"})
    d.block("c", (3.3, 0.0), labels["controller"], width=1.6)
    d.summer("sd", (5.4, 0.0), signs={"w": "+", "n": "+"})
    d.block("g", (7.0, 0.0), labels["plant"], width=1.7)
    d.wire([(0.0, 0.0), d.port("s1", "w")], label="$r$", label_offset=(-0.2, 0.05))
    d.wire([d.port("s1", "e"), d.port("s2", "w")])
    d.wire([d.port("s2", "e"), d.port("c", "w")])
    d.wire([d.port("c", "e"), d.port("sd", "w")], label="$u$", label_offset=(-0.2, 0.05))
    d.wire([(5.4, 0.95), d.port("sd", "n")], label="$d$", label_offset=(0.18, -0.1))
    d.wire([d.port("sd", "e"), d.port("g", "w")])
    d.wire([d.port("g", "e"), (9.0, 0.0)], label="$y$", label_offset=(0.35, 0.05))
    # predictor: u -> fast part -> (branch) -> slow part ; S3 = fast - fast*slow
    d.node((4.4, 0.0))
    d.block("p1", (5.3, y_pred), labels["fast"], width=1.15)
    d.block("p2", (7.0, y_pred), labels["slow"], width=1.15)
    d.summer("s3", (7.9, y_sum3), signs={"w": "+", "n": "−"})
    d.wire([(4.4, 0.0), (4.4, y_pred), d.port("p1", "w")])
    d.node((6.15, y_pred))
    d.wire([d.port("p1", "e"), d.port("p2", "w")])
    d.wire([(6.15, y_pred), (6.15, y_sum3), d.port("s3", "w")])
    d.wire([d.port("p2", "e"), (7.9, y_pred), d.port("s3", "n")])
    d.wire([d.port("s3", "s"), (7.9, y_ret), (2.0, y_ret), d.port("s2", "s")])
    d.text((4.9, y_ret - 0.22), labels["feedback"])
    # output feedback
    d.node((8.45, 0.0))
    d.wire([(8.45, 0.0), (8.45, y_fb), (1.0, y_fb), d.port("s1", "s")])
    d.frame((3.95, y_sum3 - 0.45), (8.25, -0.55), frame_label)
    d.fit()
    return d.artists


def draw_fosp_structure(ax: Axes | None = None):
    """Draw the paper's Fig. 1: the (PI)^lam controller with the Smith-like predictor.

    The loop equations read off the drawing are ``u = Gc (r - y - G3 u)`` and
    ``y = G (u + d)`` with ``G3 = Gp1 (1 - Gp2)``. Returns the artists.
    """
    labels = {
        "controller": r"$(k_p + k_i/s)^{\lambda}$",
        "plant": r"$K/(Ts+1)^{n}$",
        "fast": r"$G_{p1}(s)$",
        "slow": r"$G_{p2}(s)$",
        "feedback": r"$G_3 u = G_{p1}(1-G_{p2})\,u$",
    }
    return _predictor_loop(ax, labels, "Smith-like predictor")


def draw_smith_predictor(ax: Axes | None = None):
    """Draw the paper's Fig. 2: a classical Smith predictor (model G_mo e^{-tau s}).

    Same topology as Fig. 1: the delay-free model plays the part of ``Gp1`` and
    the delay that of ``Gp2``. Returns the artists.
    """
    labels = {
        "controller": r"$C(s)$",
        "plant": r"$G_{p}(s)\,e^{-\tau_p s}$",
        "fast": r"$G_{mo}(s)$",
        "slow": r"$e^{-\tau s}$",
        "feedback": r"$G_{mo}(1-e^{-\tau s})\,u$",
    }
    return _predictor_loop(ax, labels, "Smith predictor")


def draw_equivalent_structure(ax: Axes | None = None):
    """Draw the paper's Fig. 3: one feedback loop with the equivalent controller G_ec.

    ``Gec = Gc / (1 + Gc G3)`` (paper, Eq. 5). Returns the artists.
    """
    ax = plt.gca() if ax is None else ax
    d = BlockDiagram(ax)
    d.summer("s1", (1.0, 0.0), signs={"w": "+", "s": "−"})
    d.block("gec", (2.9, 0.0), r"$G_{ec}(s)$", width=1.6)
    d.summer("sd", (5.0, 0.0), signs={"w": "+", "n": "+"})
    d.block("g", (6.5, 0.0), r"$K/(Ts+1)^{n}$", width=1.7)
    d.wire([(0.0, 0.0), d.port("s1", "w")], label="$r$", label_offset=(-0.2, 0.05))
    d.wire([d.port("s1", "e"), d.port("gec", "w")])
    d.wire([d.port("gec", "e"), d.port("sd", "w")], label="$u$", label_offset=(0.0, 0.05))
    d.wire([(5.0, 0.95), d.port("sd", "n")], label="$d$", label_offset=(0.18, -0.1))
    d.wire([d.port("sd", "e"), d.port("g", "w")])
    d.wire([d.port("g", "e"), (8.6, 0.0)], label="$y$", label_offset=(0.35, 0.05))
    d.node((8.0, 0.0))
    d.wire([(8.0, 0.0), (8.0, -1.1), (1.0, -1.1), d.port("s1", "s")])
    d.fit()
    return d.artists
