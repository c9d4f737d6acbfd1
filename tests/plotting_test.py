"""Tests of fosp_utils.plotting: the chi colour scale and the plot primitives."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.colors import to_hex  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

from fosp_utils import plotting as P  # noqa: E402


@pytest.fixture(autouse=True)
def _no_show(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("plotting helpers must never call plt.show()")

    monkeypatch.setattr(plt, "show", refuse)


def test_chi_scale_anchors():
    assert to_hex(P.chi_color(0.2)) == "#08519c"
    assert to_hex(P.chi_color(1.0)) == "#222222"
    assert to_hex(P.chi_color(1.8)) == "#a50f15"


def test_chi_scale_is_fixed_and_clipped():
    assert P.chi_color(0.05) == P.chi_color(0.2)
    assert P.chi_color(3.0) == P.chi_color(1.8)
    assert len({P.chi_color(c) for c in P.CHI_VALUES}) == 9


def test_chi_scale_blue_below_one_red_above():
    for chi in (0.2, 0.4, 0.6, 0.8):
        r, _, b, _ = P.chi_color(chi)
        assert b > r
    for chi in (1.2, 1.4, 1.6, 1.8):
        r, _, b, _ = P.chi_color(chi)
        assert r > b


def test_chi_color_rejects_non_numbers():
    with pytest.raises(ValueError, match="chi"):
        P.chi_color("wide")


def test_chi_label():
    assert P.chi_label(0.8) == "χ = 0.8"


def test_style_call_sets_rcparams():
    with matplotlib.rc_context():
        P.use_book_style()
        for key, value in P.BOOK_RC.items():
            if key != "figure.figsize":
                assert matplotlib.rcParams[key] == value
        assert tuple(matplotlib.rcParams["figure.figsize"]) == P.BOOK_RC["figure.figsize"]


@pytest.mark.parametrize(
    ("func", "style"),
    [(P.plot_setpoint, P.SETPOINT_STYLE), (P.plot_exact, P.EXACT_STYLE),
     (P.plot_approx, P.APPROX_STYLE), (P.plot_control, P.CONTROL_STYLE)],
)
def test_time_primitives_draw_one_line_with_their_style(func, style):
    fig, ax = plt.subplots()
    t = np.linspace(0, 10, 11)
    line = func(t, np.sin(t), ax=ax)
    assert isinstance(line, Line2D) and line in ax.lines
    assert line.get_label() == style["label"]
    np.testing.assert_array_equal(line.get_xdata(), t)
    # keyword arguments override the style
    line2 = func(t, t, ax=ax, color="C3", label="other")
    assert line2.get_label() == "other" and line2.get_color() == "C3"


def test_time_primitives_use_current_axes_when_ax_is_none():
    fig, ax = plt.subplots()
    line = P.plot_exact([0, 1], [0, 1])
    assert line.axes is ax


def test_time_primitives_reject_mismatched_shapes():
    with pytest.raises(ValueError, match="one shape"):
        P.plot_control([0, 1, 2], [0, 1])


def test_bode_of_a_first_order_lag():
    w = np.array([0.01, 1.0, 100.0])
    mag, ph = P.plot_bode(w, 1.0 / (1j * w + 1.0))
    np.testing.assert_allclose(mag.get_ydata()[1], -10 * np.log10(2.0), rtol=1e-12)
    np.testing.assert_allclose(ph.get_ydata()[1], -45.0, rtol=1e-12)
    assert mag.axes is not ph.axes


def test_bode_unwraps_phase():
    w = np.logspace(-2, 2, 200)
    _, ph = P.plot_bode(w, (1j * w + 1.0) ** -4.0)
    assert ph.get_ydata()[-1] < -350.0


def test_bode_rejects_non_positive_frequencies():
    with pytest.raises(ValueError, match="w must be > 0"):
        P.plot_bode(np.array([0.0, 1.0]), np.array([1.0, 1.0]))


def test_pareto_front_sorted_scaled_and_coloured():
    fig, ax = plt.subplots()
    j1 = np.array([300.0, 100.0, 200.0])
    j2 = np.array([1.0, 3.0, 2.0])
    markers, line = P.plot_pareto_front(j1, j2, 0.6, ax=ax)
    np.testing.assert_allclose(markers.get_xdata(), [1.0, 2.0, 3.0])   # J1 / 100, sorted
    np.testing.assert_allclose(markers.get_ydata(), [3.0, 2.0, 1.0])
    assert markers.get_color() == P.chi_color(0.6)
    assert markers.get_label() == "χ = 0.6"
    assert line.get_label().startswith("_")                            # not in the legend


def test_pareto_front_single_point_and_mismatch():
    fig, ax = plt.subplots()
    assert len(P.plot_pareto_front([1.0], [2.0], 1.0, ax=ax)) == 1
    with pytest.raises(ValueError, match="one shape"):
        P.plot_pareto_front([1.0, 2.0], [2.0], 1.0, ax=ax)


def test_pareto_fronts_one_entry_per_chi_in_order():
    fig, ax = plt.subplots()
    fronts = {1.2: ([1.0, 2.0], [2.0, 1.0]), 0.4: ([3.0], [4.0])}
    drawn = P.plot_pareto_fronts(fronts, ax=ax)
    assert list(drawn) == [0.4, 1.2]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["χ = 0.4", "χ = 1.2"]
    assert "× 0.01" in ax.get_xlabel()


def test_chi_colorbar_on_several_axes():
    fig, axes = plt.subplots(2, 2)
    cbar = P.chi_colorbar(axes[:, 1])
    np.testing.assert_allclose(cbar.get_ticks(), P.CHI_VALUES)


@pytest.mark.parametrize(
    ("draw", "labels"),
    [(P.draw_fosp_structure, ["$G_{p1}(s)$", "$G_{p2}(s)$", "$r$", "$y$", "$d$", "$u$"]),
     (P.draw_smith_predictor, ["$G_{mo}(s)$", r"$e^{-\tau s}$"]),
     (P.draw_equivalent_structure, ["$G_{ec}(s)$", "$r$", "$y$"])],
)
def test_block_diagrams_draw_their_labels(draw, labels):
    fig, ax = plt.subplots()
    artists = draw(ax)
    assert artists and all(a.axes is ax or a.figure is fig for a in artists)
    texts = {t.get_text() for t in ax.texts}
    for label in labels:
        assert label in texts
    assert not ax.axison
    fig.canvas.draw()      # every mathtext label must render


def test_block_diagram_ports_and_validation():
    fig, ax = plt.subplots()
    d = P.BlockDiagram(ax)
    d.block("c", (2.0, 1.0), "C", width=1.0, height=0.5)
    d.summer("s", (0.0, 1.0), radius=0.2, signs={"w": "+"})
    assert d.port("c", "w") == (1.5, 1.0)
    assert d.port("c", "n") == (2.0, 1.25)
    assert d.port("s", "e") == (0.2, 1.0)
    with pytest.raises(ValueError, match="name"):
        d.port("missing", "w")
    with pytest.raises(ValueError, match="side"):
        d.port("c", "up")
    with pytest.raises(ValueError, match="points"):
        d.wire([(0.0, 0.0)])


def test_bode_takes_the_exact_loop_as_frequency_response_data():
    from fosp_utils import Design, loop_frd

    w = np.logspace(-3, 0, 50)
    frd = loop_frd(Design(0.4, 0.015, 1.0, 4.0), omega=w)
    mag, ph = P.plot_bode(frd)
    # L = C G for chi = n; |L| in dB from the transfer functions' own algebra
    H = (0.4 + 0.015 / (1j * w)) / (20j * w + 1) ** 4
    np.testing.assert_allclose(mag.get_ydata(), 20 * np.log10(np.abs(H)), rtol=1e-12)
    with pytest.raises(ValueError, match="SISO"):
        P.plot_bode(frd, H)
