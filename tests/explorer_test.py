"""Tests of fosp_utils.explorer: the data it embeds and the HTML it renders."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path

import bokeh
import numpy as np
import pytest

from fosp_utils import PAPER_SCENARIO, Scenario, simulate
from fosp_utils import explorer as E
from fosp_utils.plotting import chi_color

# Three designs inside the stable region (lam + chi <= 2), two chi values: a
# stand-in for a front table that needs no stored results.
FRONT = {
    "chi": np.array([0.8, 0.8, 1.4]),
    "kp": np.array([6.0, 0.5, 3.0]),
    "ki": np.array([0.3, 0.02, 0.1]),
    "lam": np.array([1.1, 1.0, 0.5]),
}


def _front():
    f = dict(FRONT)
    ev = [simulate(*(f[k][i] for k in ("kp", "ki", "lam", "chi"))) for i in range(3)]
    f["itae"] = np.array([e.itae for e in ev])
    f["energy"] = np.array([e.energy for e in ev])
    return f


@pytest.fixture(scope="module")
def data():
    return E.front_responses(_front())


# ------------------------------------------------------------------ time grid


def test_time_indices_dense_after_each_step_and_sparse_between():
    sc = PAPER_SCENARIO
    idx = E.time_indices(sc, points_per_event=120)
    t = sc.time()[idx]
    assert idx[0] == 0 and idx[-1] == sc.n_steps and np.all(np.diff(idx) > 0)
    # the samples around both steps: just before, at, and one dt after
    for te in (sc.t_r, sc.t_d):
        for s in (te - sc.dt, te, te + sc.dt):
            assert np.any(np.isclose(t, s)), s
    # a few hundred points instead of 8001
    assert 150 < len(idx) < 300
    # the first 10 s after each step hold far more points than a uniform grid would
    for te in (sc.t_r, sc.t_d):
        near = np.sum((t > te) & (t <= te + 10))
        assert near > 10 * len(idx) * 10 / sc.t_end


@pytest.mark.parametrize("bad", [1, 0, 2.5, True, "10"])
def test_time_indices_rejects_bad_point_count(bad):
    with pytest.raises(ValueError, match="points_per_event"):
        E.time_indices(PAPER_SCENARIO, bad)


def test_decimate_keeps_extremes_of_each_signal():
    t = np.linspace(0, 10, 1001)
    y = np.sin(t)
    u = np.where(np.arange(t.size) == 333, 55.0, 0.0)  # a one-sample kick off the grid
    tt, yy, uu = E.decimate(t, (y, u), np.array([0, 500, 1000]))
    assert uu.max() == pytest.approx(55.0)
    assert yy.max() == pytest.approx(1.0, abs=1e-4) and yy.min() == pytest.approx(-1.0, abs=1e-4)
    assert tt.dtype == np.float32 and np.all(np.diff(tt) > 0)


def test_decimate_rejects_unbounded_signal():
    t = np.arange(5.0)
    with pytest.raises(ValueError, match="finite"):
        E.decimate(t, (np.full(5, np.nan),), np.array([0, 4]))


# ------------------------------------------------------------------ data vs simulator


def test_responses_match_an_independent_simulation(data):
    assert data.chis == (0.8, 1.4)
    assert data.n_designs == 3
    f = _front()
    for chi, d in data.designs.items():
        # sorted by increasing ITAE within a chi
        assert np.all(np.diff(d["itae"]) >= 0)
        for k in range(len(d["kp"])):
            full = simulate(d["kp"][k], d["ki"][k], d["lam"][k], chi)
            # this row is one of the input rows with the same objectives
            i = int(np.argmin(abs(f["itae"] - d["itae"][k])))
            assert f["kp"][i] == d["kp"][k] and f["energy"][i] == d["energy"][k]
            t, y, u = d["t"][k], d["y"][k], d["u"][k]
            # each kept sample is the full-grid sample at that time (to the stored rounding)
            j = np.rint(t.astype(float) / PAPER_SCENARIO.dt).astype(int)
            np.testing.assert_allclose(t, full.t[j], atol=1e-4)
            np.testing.assert_allclose(y, full.y[j], atol=1e-4)
            np.testing.assert_allclose(u, full.u[j], atol=1e-4)
            # the kick and the load peak keep their full height
            assert u.max() == pytest.approx(full.u.max(), abs=1e-4)
            assert y[t >= 500].max() == pytest.approx(full.y[full.t >= 500].max(), abs=1e-4)
            assert len(t) < 300


def test_kick_is_r_kp_to_the_lam(data):
    # closed form: at the set-point step u jumps by r * kp**lam (high-frequency gain of Gc)
    for d in data.designs.values():
        for kp, lam, t, u in zip(d["kp"], d["lam"], d["t"], d["u"], strict=True):
            k = int(np.flatnonzero(np.isclose(t, PAPER_SCENARIO.t_r))[0])
            assert u[k] - u[k - 1] == pytest.approx(kp**lam, rel=1e-3)


def test_front_table_missing_column():
    f = _front()
    del f["energy"]
    with pytest.raises(ValueError, match="energy"):
        E.front_responses(f)


def test_unstable_front_design_is_refused():
    f = {k: v[:1].copy() for k, v in _front().items()}
    f["kp"][:], f["ki"][:], f["lam"][:], f["chi"][:] = 5.0, 0.5, 1.9, 1.9
    assert not simulate(5.0, 0.5, 1.9, 1.9).stable   # lam + chi > 2 and a large gain
    with pytest.raises(ValueError, match="unstable"):
        E.front_responses(f)


# ------------------------------------------------------------------ HTML


class _Tags(HTMLParser):
    def __init__(self):
        super().__init__()
        self.srcs, self.scripts, self.ids, self.bodies = [], 0, [], []
        self._in_script = False

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        for key in ("src", "href"):
            if a.get(key):
                self.srcs.append(a[key])
        if tag == "script":
            self.scripts += 1
            self._in_script = True
            self.bodies.append("")
        if a.get("id"):
            self.ids.append(a["id"])

    def handle_endtag(self, tag):
        if tag == "script":
            self._in_script = False

    def handle_data(self, data):
        if self._in_script:
            self.bodies[-1] += data


def _docs_json(html: str) -> dict:
    m = re.search(r"const docs_json = '(.*?)';\n", html, re.S)
    assert m, "no embedded document"
    return json.loads(m.group(1).encode().decode("unicode_escape"))


def test_html_loads_nothing_from_elsewhere(data):
    html = E.explorer_html(data)
    tags = _Tags()
    tags.feed(html)
    assert tags.scripts >= 3           # BokehJS core, widgets, the document
    assert tags.srcs == []             # everything inline: no src or href at all
    # BokehJS itself (core, then widgets) is inline, in the version that wrote the document
    core, widgets, document = tags.bodies[0], tags.bodies[1], tags.bodies[-1]
    assert len(core) > 500_000 and len(widgets) > 100_000
    assert f'"{bokeh.__version__}"' in core and f'"{bokeh.__version__}"' in widgets
    assert "Bokeh.embed.embed_items" in document
    assert len(html) < 3_000_000


def test_html_embeds_the_data_and_the_chi_colours(data):
    html = E.explorer_html(data)
    doc = _docs_json(html)
    text = json.dumps(doc)
    for chi in data.chis:
        assert f"fosp-front-{chi:.1f}" in text
        r, g, b, _ = chi_color(chi)
        assert "#" + "".join(f"{round(c * 255):02x}" for c in (r, g, b)) in text
    assert "fosp-response" in text and "CustomJS" in text and "CheckboxGroup" in text


def test_html_is_deterministic_across_processes(data):
    html = E.explorer_html(data)
    assert E.explorer_html(data) == html
    # a fresh interpreter, with other Bokeh models made first, renders the same bytes
    here = str(Path(__file__).parent)
    code = (
        f"import sys, numpy as np; sys.path.insert(0, {here!r})\n"
        "from bokeh.plotting import figure; figure(); figure()\n"
        "import explorer_test as T; from fosp_utils import explorer as E\n"
        "sys.stdout.write(E.explorer_html(E.front_responses(T._front())))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out == html


def test_ids_do_not_leak_into_later_documents(data):
    from bokeh.models import Div

    E.explorer_html(data)
    later = Div()
    n = int(later.id.removeprefix("p"))
    assert n > 1000 + 50   # above every id the explorer handed out


def test_bad_prefix():
    with pytest.raises(ValueError, match="prefix"):
        E.explorer_html(E.FrontResponses((), {}, PAPER_SCENARIO), prefix="a b")


def test_other_scenario_is_used():
    sc = Scenario(t_r=2.0, t_d=100.0, t_end=200.0)
    f = {k: v[:1] for k, v in FRONT.items()}
    f["itae"] = np.array([1.0])
    f["energy"] = np.array([1.0])
    d = E.front_responses(f, scenario=sc).designs[0.8]
    assert d["t"][0][-1] == pytest.approx(200.0)


def test_stored_paper_front_round_trips():
    """On the stored paper sweep (skipped without it): one chi's front, as the page shows it."""
    from fosp_utils import results

    try:
        sweep = results.load_paper(compute=False)
    except results.MissingResults:
        pytest.skip("no stored paper sweep (make sweep, or set FOSP_RESULTS)")
    table = sweep.table("front")
    keep = np.isclose(table["chi"], 1.0)
    front = {k: v[keep] for k, v in table.items()}
    d = E.front_responses(front).designs[1.0]
    # the same designs with the stored objectives, in increasing ITAE
    order = np.argsort(front["itae"], kind="stable")
    for k in ("kp", "ki", "lam", "itae", "energy"):
        np.testing.assert_array_equal(d[k], front[k][order])
    for k in range(len(d["kp"])):
        full = simulate(d["kp"][k], d["ki"][k], d["lam"][k], 1.0)
        assert full.itae == pytest.approx(d["itae"][k], rel=1e-9)
        assert full.energy == pytest.approx(d["energy"][k], rel=1e-9)
        assert d["u"][k].max() == pytest.approx(full.u.max(), abs=1e-4)
