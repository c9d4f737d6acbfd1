"""An interactive explorer of the Pareto fronts that works in a static page, offline.

The explorer is a Bokeh document: the Pareto fronts (J1 against J2, one
renderer per chi, in the book's chi colours), a check box per chi, and the
output ``y(t)`` and controller output ``u(t)`` of one design on the paper's
scenario. Hovering a design shows its gains and objectives and draws its
response, as does clicking it (for touch screens); the design drawn is ringed
on the fronts. Everything the page needs is in the
page: BokehJS inline, the responses precomputed here by the exact simulator
and decimated, and small CustomJS callbacks that swap the drawn response. No
server, kernel or network is involved.

* :func:`time_indices` picks the non-uniform time grid the responses are
  kept on (dense after the set-point and the load step);
* :func:`front_responses` simulates every front design and decimates its
  response, keeping each signal's extremes;
* :func:`build_explorer` lays out the Bokeh models;
* :func:`explorer_html` renders them, with BokehJS, to one deterministic
  HTML fragment.
"""

from __future__ import annotations

import contextlib
import itertools
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from matplotlib.colors import to_hex
from numpy.typing import NDArray

from fosp_utils.plotting import chi_color, chi_label
from fosp_utils.scenario import PAPER_SCENARIO, Scenario
from fosp_utils.simulate import simulate

__all__ = [
    "FrontResponses",
    "time_indices",
    "decimate",
    "front_responses",
    "build_explorer",
    "explorer_html",
]

#: Decimals kept in the stored responses. Far below what a plot resolves, and
#: coarse enough that the last-bit differences between machines almost never
#: change the stored page (nbval compares it).
DECIMALS = 4

_DESIGN_COLUMNS = ("chi", "kp", "ki", "lam", "itae", "energy")


def time_indices(scenario: Scenario = PAPER_SCENARIO, points_per_event: int = 120) -> NDArray:
    """Indices into ``scenario.time()`` of the explorer's non-uniform time grid.

    After each step (set point at ``t_r``, load at ``t_d``) the offsets grow
    geometrically from one sample to the next event (or the horizon), so the
    control kick right after ``t_r`` and the load peak after ``t_d`` are
    resolved while the long flat stretches cost a few points. The sample just
    before each step is kept too, so the steps are drawn as steps.

    Parameters
    ----------
    scenario : Scenario
        Its grid spacing ``dt`` and event times define the grid.
    points_per_event : int
        Geometric offsets after each event, >= 2 (duplicates after rounding to
        the grid are dropped, so a few less are kept).

    Returns
    -------
    ndarray of int
        Strictly increasing, from 0 to ``scenario.n_steps``.
    """
    if not isinstance(scenario, Scenario):
        raise ValueError(f"scenario must be a fosp_utils.scenario.Scenario, got {scenario!r}")
    if isinstance(points_per_event, bool) or not isinstance(points_per_event, (int, np.integer)) \
            or points_per_event < 2:
        raise ValueError(f"points_per_event must be an integer >= 2, got {points_per_event!r}")
    n = scenario.n_steps
    events = [round(scenario.t_r / scenario.dt), round(scenario.t_d / scenario.dt)]
    keep = [np.array([0, n])]
    for start, stop in zip(events, [*events[1:], n], strict=True):
        span = stop - start
        keep.append(np.array([max(start - 1, 0), start]))
        if span > 0:
            offsets = np.geomspace(1, span, int(points_per_event))
            keep.append(start + np.rint(offsets).astype(np.int64))
    idx = np.unique(np.concatenate(keep))
    return idx[(idx >= 0) & (idx <= n)]


def decimate(t: NDArray, signals: Sequence[NDArray], indices: NDArray) -> tuple[NDArray, ...]:
    """Keep ``indices`` plus the index of each signal's maximum and minimum.

    Parameters
    ----------
    t : ndarray
        Time grid (s).
    signals : sequence of ndarray
        Signals on ``t``, all finite.
    indices : ndarray of int
        The shared grid (from :func:`time_indices`).

    Returns
    -------
    tuple of ndarray
        ``(t, *signals)`` on the kept samples, as float32 rounded to
        :data:`DECIMALS` decimals.
    """
    t = np.asarray(t, dtype=float)
    arrays = [np.asarray(s, dtype=float) for s in signals]
    for a in arrays:
        if a.shape != t.shape:
            raise ValueError(f"every signal must have the shape of t {t.shape}, got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError("signals must be finite (an unstable design has no response)")
    extremes = [f(a) for a in arrays for f in (np.argmax, np.argmin)]
    keep = np.unique(np.concatenate([np.asarray(indices, dtype=np.int64), extremes]))
    return tuple(np.round(a[keep], DECIMALS).astype(np.float32) for a in (t, *arrays))


@dataclass(frozen=True)
class FrontResponses:
    """The front designs of a sweep with their decimated responses.

    Attributes
    ----------
    chis : tuple of float
        Predictor orders, increasing.
    designs : dict of float to dict
        Per chi, the columns ``chi, kp, ki, lam, itae, energy`` (float arrays,
        sorted by increasing ITAE) and ``t, y, u`` (one float32 array per
        design: time in s, output, controller output).
    scenario : Scenario
    """

    chis: tuple[float, ...]
    designs: dict[float, dict[str, object]]
    scenario: Scenario

    @property
    def n_designs(self) -> int:
        """Number of designs over all chi."""
        return sum(len(d["kp"]) for d in self.designs.values())  # type: ignore[arg-type]


def front_responses(front: Mapping[str, NDArray], scenario: Scenario = PAPER_SCENARIO,
                    points_per_event: int = 120) -> FrontResponses:
    """Simulate every design of a front table and keep its decimated response.

    Parameters
    ----------
    front : mapping
        A front table as returned by ``Sweep.table("front")``: columns
        ``chi, kp, ki, lam, itae, energy`` (ITAE in s^2).
    scenario : Scenario
        The scenario the fronts were computed on (the paper's by default).
    points_per_event : int
        As in :func:`time_indices`.

    Returns
    -------
    FrontResponses

    Raises
    ------
    ValueError
        If a column is missing, or a front design is unstable when simulated
        again (a front holds finite scores only).
    """
    missing = [k for k in _DESIGN_COLUMNS if k not in front]
    if missing:
        raise ValueError(f"front table lacks columns {missing}; needs {list(_DESIGN_COLUMNS)}")
    cols = {k: np.asarray(front[k], dtype=float) for k in _DESIGN_COLUMNS}
    indices = time_indices(scenario, points_per_event)
    designs: dict[float, dict[str, object]] = {}
    chis = tuple(sorted({round(float(c), 12) for c in cols["chi"]}))
    for chi in chis:
        rows = np.flatnonzero(np.isclose(cols["chi"], chi, rtol=0, atol=1e-12))
        rows = rows[np.argsort(cols["itae"][rows], kind="stable")]
        entry: dict[str, object] = {k: cols[k][rows] for k in _DESIGN_COLUMNS}
        ts, ys, us = [], [], []
        for i in rows:
            resp = simulate(cols["kp"][i], cols["ki"][i], cols["lam"][i], cols["chi"][i],
                            scenario=scenario)
            if not resp.stable:
                raise ValueError(f"front design {i} (chi={chi}) is unstable when simulated")
            t, y, u = decimate(resp.t, (resp.y, resp.u), indices)
            ts.append(t)
            ys.append(y)
            us.append(u)
        entry.update(t=ts, y=ys, u=us)
        designs[chi] = entry
    return FrontResponses(chis, designs, scenario)


# --------------------------------------------------------------------------- Bokeh document

# Shown when a design is hovered or clicked: copy its response into the drawn
# source, colour the lines by its chi and describe it. `src` is the front source
# of one chi, `i` a row of it.
_SHOW_JS = """
function show(src, i) {
  const d = src.data;
  resp.data = {t: d.t[i], y: d.y[i], u: d.u[i]};
  for (const r of lines) { r.glyph.line_color = d.color[i]; }
  const f = (v, n) => Number(Number(v).toPrecision(n));
  const g = (v, k) => Number(v).toLocaleString("en-US", {minimumFractionDigits: k,
                                                        maximumFractionDigits: k});
  info.text = `<b>χ = ${g(d.chi[i], 1)}</b>: k<sub>p</sub> = ${f(d.kp[i], 4)},
    k<sub>i</sub> = ${f(d.ki[i], 4)} s<sup>-1</sup>, λ = ${f(d.lam[i], 4)} &nbsp;|&nbsp;
    ITAE J<sub>1</sub> = ${g(d.itae[i], 0)} s², energy J<sub>2</sub> = ${g(d.energy[i], 1)}`;
  shown.data = {itae: [d.itae[i]], energy: [d.energy[i]]};
}
"""

_HOVER_JS = _SHOW_JS + """
const hits = cb_data.index.indices;
if (hits.length > 0) { show(src, hits[0]); }
"""

_TAP_JS = _SHOW_JS + """
const hits = src.selected.indices;
if (hits.length > 0) { show(src, hits[0]); }
"""

_CHECKBOX_JS = """
const on = new Set(cb_obj.active);
fronts.forEach((r, k) => { r.visible = on.has(k); });
"""


def build_explorer(data: FrontResponses, width: int = 660, initial: float | None = 1.0):
    """The explorer's Bokeh layout: fronts, chi check boxes, y(t), u(t) and a caption line.

    Parameters
    ----------
    data : FrontResponses
    width : int
        Width of the plots in CSS pixels.
    initial : float or None
        chi of the design drawn when the page opens (its lowest-ITAE design);
        the lowest chi if absent from ``data``.

    Returns
    -------
    bokeh.models.LayoutDOM
        Named models for scripted checks: ``fosp-front-<chi>`` (front sources),
        ``fosp-response`` (the drawn response), ``fosp-fronts-plot``,
        ``fosp-chi-boxes``.
    """
    from bokeh.layouts import column, row
    from bokeh.models import CheckboxGroup, ColumnDataSource, CustomJS, Div, NumeralTickFormatter
    from bokeh.plotting import figure

    if not data.chis:
        raise ValueError("data holds no front")
    # Bokeh numbers its models in creation order (see _deterministic_ids), so
    # the steps below create them in a fixed order.
    fronts_plot = figure(width=width, height=380, name="fosp-fronts-plot",
                         x_axis_label="J1 = ITAE (s²)", y_axis_label="J2 = energy of u",
                         tools="pan,box_zoom,wheel_zoom,reset,save", toolbar_location="above",
                         title="Pareto fronts: hover or click a design to draw its "
                               "response (ringed)")
    resp = ColumnDataSource(data={"t": [], "y": [], "u": []}, name="fosp-response")
    shown = ColumnDataSource(data={"itae": [], "energy": []}, name="fosp-shown")
    info = Div(text="", width=width, name="fosp-info")
    y_plot, u_plot, lines = _response_plots(data.scenario, resp, width)
    fronts_plot.xaxis.formatter = NumeralTickFormatter(format="0,0")
    fronts_plot.yaxis.formatter = NumeralTickFormatter(format="0,0")
    renderers = _draw_fronts(fronts_plot, data, {"resp": resp, "lines": lines, "info": info,
                                                 "shown": shown})
    boxes = CheckboxGroup(labels=[chi_label(c) for c in data.chis], inline=True,
                          active=list(range(len(data.chis))), name="fosp-chi-boxes")
    boxes.js_on_change("active", CustomJS(args={"fronts": renderers}, code=_CHECKBOX_JS))
    _show_first(data, initial, resp, shown, lines, info)
    return column(row(Div(text="<b>show</b>"), boxes), fronts_plot, info, y_plot, u_plot)


def _response_plots(sc: Scenario, resp, width: int):
    """The y(t) and u(t) plots (shared time axis) and the two lines drawn from ``resp``."""
    from bokeh.models import Span
    from bokeh.plotting import figure

    y_plot = figure(width=width, height=230, y_axis_label="output y",
                    tools="xpan,xwheel_zoom,box_zoom,reset", toolbar_location="above")
    u_plot = figure(width=width, height=230, x_range=y_plot.x_range,
                    x_axis_label="t (s)", y_axis_label="controller output u",
                    tools="xpan,xwheel_zoom,box_zoom,reset", toolbar_location="above")
    y_plot.step(x=[0.0, sc.t_r, sc.t_end], y=[0.0, sc.r, sc.r], mode="after",
                line_color="#888888", line_dash="dashed", legend_label="set point r")
    for p in (y_plot, u_plot):
        for t_event in (sc.t_r, sc.t_d):
            p.add_layout(Span(location=t_event, dimension="height", line_color="#bbbbbb",
                              line_dash="dotted"))
    lines = [y_plot.line("t", "y", source=resp, line_width=1.8, legend_label="output y"),
             u_plot.line("t", "u", source=resp, line_width=1.5)]
    y_plot.legend.location = "top_left"
    return y_plot, u_plot, lines


def _draw_fronts(fronts_plot, data: FrontResponses, shared: dict) -> list:
    """One scatter per front with its hover and tap callbacks, the ring, the legend."""
    from bokeh.models import ColumnDataSource, CustomJS, HoverTool, Legend, LegendItem, TapTool

    renderers, items = [], []
    for chi in data.chis:
        d = data.designs[chi]
        color = to_hex(chi_color(chi))
        n = len(d["kp"])  # type: ignore[arg-type]
        src = ColumnDataSource(data={**{k: d[k] for k in _DESIGN_COLUMNS},
                                     "t": d["t"], "y": d["y"], "u": d["u"],
                                     "color": [color] * n},
                               name=f"fosp-front-{chi:.1f}")
        r = fronts_plot.scatter("itae", "energy", source=src, size=8, fill_color=color,
                                line_color=color, fill_alpha=0.75,
                                selection_line_color="#000000", selection_line_width=2,
                                nonselection_fill_alpha=0.75, nonselection_line_alpha=0.75)
        args = {"src": src, **shared}
        fronts_plot.add_tools(HoverTool(
            renderers=[r], callback=CustomJS(args=args, code=_HOVER_JS),
            tooltips=[("χ", "@chi{0.0}"), ("kp", "@kp{0.0000}"), ("ki", "@ki{0.0000} 1/s"),
                      ("λ", "@lam{0.0000}"), ("ITAE", "@itae{0,0} s²"),
                      ("energy", "@energy{0,0.0}")]))
        src.selected.js_on_change("indices", CustomJS(args=args, code=_TAP_JS))
        renderers.append(r)
        # The legend draws a stand-in of each front: Bokeh draws no legend glyph
        # for a renderer that holds a selection.
        proxy = fronts_plot.scatter(x=[np.nan], y=[np.nan], size=8, fill_color=color,
                                    line_color=color, fill_alpha=0.75)
        items.append(LegendItem(label=chi_label(chi), renderers=[proxy]))
    fronts_plot.add_tools(TapTool(renderers=renderers))
    fronts_plot.scatter("itae", "energy", source=shared["shown"], size=16, fill_alpha=0,
                        line_color="#000000", line_width=2)
    fronts_plot.add_layout(Legend(items=items), "right")
    return renderers


def _show_first(data: FrontResponses, initial: float | None, resp, shown, lines, info) -> None:
    """Draw one design when the page opens, so the response plots are never empty."""
    first = initial if initial in data.designs else data.chis[0]
    d0 = data.designs[first]
    resp.data = {"t": d0["t"][0], "y": d0["y"][0], "u": d0["u"][0]}  # type: ignore[index]
    shown.data = {"itae": [float(d0["itae"][0])], "energy": [float(d0["energy"][0])]}  # type: ignore[index]
    for ln in lines:
        ln.glyph.line_color = to_hex(chi_color(first))
    info.text = (f"<b>χ = {first:.1f}</b> (lowest ITAE): "
                 f"k<sub>p</sub> = {d0['kp'][0]:.4g}, k<sub>i</sub> = {d0['ki'][0]:.4g} "
                 f"s<sup>-1</sup>, λ = {d0['lam'][0]:.4g} &nbsp;|&nbsp; "
                 f"ITAE J<sub>1</sub> = {d0['itae'][0]:,.0f} s², "
                 f"energy J<sub>2</sub> = {d0['energy'][0]:,.1f}")  # type: ignore[index]


@contextlib.contextmanager
def _deterministic_ids(prefix: str) -> Iterator[None]:
    """Bokeh ids from fixed counters while the document is built and rendered.

    Bokeh numbers its models with a process-wide counter and names the embedded
    document and its elements with random UUIDs; the same explorer would then
    render differently in every kernel. Inside this block models are numbered
    from a fixed start and the embed ids are ``<prefix>-<k>``. The process
    counter afterwards resumes above every id handed out, so later documents
    cannot collide with this one.
    """
    import bokeh.embed.elements as elements
    import bokeh.embed.util as embed_util
    import bokeh.util.serialization as ser
    from bokeh.settings import settings

    counter = itertools.count(1)

    def next_id():
        return f"{prefix}-{next(counter)}"

    saved = {(embed_util, "make_globally_unique_id"): embed_util.make_globally_unique_id,
             (embed_util, "make_globally_unique_css_safe_id"):
                 embed_util.make_globally_unique_css_safe_id,
             (elements, "make_globally_unique_css_safe_id"):
                 elements.make_globally_unique_css_safe_id}
    old_counter = ser._simple_id
    settings.simple_ids.set_value(True)
    with ser._simple_id_lock:
        ser._simple_id = 999
    for (mod, name) in saved:
        setattr(mod, name, next_id)
    try:
        yield
    finally:
        for (mod, name), fn in saved.items():
            setattr(mod, name, fn)
        with ser._simple_id_lock:
            ser._simple_id = max(old_counter, ser._simple_id)
        settings.simple_ids.unset_value()


def explorer_html(data: FrontResponses, width: int = 660, prefix: str = "fosp-explorer") -> str:
    """Render the explorer to one self-contained HTML fragment.

    The fragment holds BokehJS (core and widgets, inline), the document as
    JSON, and the element it renders into. It loads nothing from elsewhere, and
    the same ``data`` gives the same bytes in every process.

    Parameters
    ----------
    data : FrontResponses
    width : int
        As in :func:`build_explorer`.
    prefix : str
        Prefix of the HTML element ids; must be unique within a page.

    Returns
    -------
    str
    """
    from bokeh.embed import components
    from bokeh.resources import Resources

    if not isinstance(prefix, str) or not prefix.replace("-", "").isalnum():
        raise ValueError(f"prefix must be letters, digits and '-', got {prefix!r}")
    resources = Resources(mode="inline", components=["bokeh", "bokeh-widgets"])
    with _deterministic_ids(prefix):
        layout = build_explorer(data, width=width)
        script, div = components(layout)
    return f'{resources.render_js()}\n{script}\n<div class="fosp-explorer">{div}</div>\n'
