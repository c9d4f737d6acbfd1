"""Export: the file's coefficients, simulated by hand, reproduce the exact loop."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
import scipy.signal

from fosp_utils import Plant, evaluate
from fosp_utils.__main__ import main
from fosp_utils.export import SOSBlock, deviation_report, export_design, simulate_sampled

DESIGN = (0.5, 0.02, 1.2, 0.8)  # moderate gain, chi < 1 (Gp1 and Gp2 pass u through)


class Section:
    """Direct form I, written independently of the package's transposed form II."""

    def __init__(self, row):
        self.b = np.asarray(row[:3], float)
        self.a = np.asarray(row[3:], float)
        assert self.a[0] == 1.0
        self.x = [0.0, 0.0]
        self.y = [0.0, 0.0]

    def out(self, v):
        b, a = self.b, self.a
        return b[0] * v + b[1] * self.x[0] + b[2] * self.x[1] - a[1] * self.y[0] - a[2] * self.y[1]

    def commit(self, v, out):
        self.x = [v, self.x[0]]
        self.y = [out, self.y[0]]


class Block:
    def __init__(self, spec):
        self.gain = spec["gain"]
        self.sections = [Section(r) for r in spec["sos"]]
        assert np.all(np.asarray(spec["state"]) == 0.0)

    def peek(self, v):
        v = self.gain * v
        for s in self.sections:
            v = s.out(v)
        return v

    def run(self, v):
        v = self.gain * v
        for s in self.sections:
            o = s.out(v)
            s.commit(v, o)
            v = o
        return v


def hand_loop(doc, plant_tf, t_end=1000.0, t_r=5.0, r=1.0, t_d=500.0, d=5.0):
    """The paper's loop from the file alone; the plant is an exact-ZOH integer model."""
    dt = doc["dt"]
    gc, g1, g2 = (Block(doc["blocks"][k]) for k in ("Gc", "Gp1", "Gp2"))
    Ad, Bd, Cd, Dd, _ = scipy.signal.cont2discrete(scipy.signal.tf2ss(*plant_tf), dt,
                                                   method="zoh")
    n = round(t_end / dt)
    x = np.zeros(Ad.shape[0])
    t = np.arange(n + 1) * dt
    ys, us = np.empty(n + 1), np.empty(n + 1)
    for k in range(n + 1):
        y = float((Cd @ x)[0])
        rk = r if t[k] >= t_r - 1e-9 else 0.0
        dk = d if t[k] >= t_d - 1e-9 else 0.0

        def q(u):  # predictor output for a trial u, without touching the states
            v = g1.peek(u)
            return v - g2.peek(v)

        # Everything is affine in u this sample: solve u = Gc(r - y - q(u)) from two probes.
        q0, q1 = q(0.0), q(1.0) - q(0.0)
        c0 = gc.peek(0.0)
        c1 = gc.peek(1.0) - c0
        u = (c0 + c1 * (rk - y - q0)) / (1.0 + c1 * q1)
        v = g1.run(u)
        w = g2.run(v)
        u_check = gc.run(rk - y - (v - w))
        assert abs(u_check - u) < 1e-9 * max(1.0, abs(u))
        ys[k], us[k] = y, u
        x = Ad @ x + (Bd * (u + dk)).ravel()
    e = t * np.abs(np.where(t >= t_r - 1e-9, r, 0.0) - ys)
    itae = dt * (e.sum() - 0.5 * (e[0] + e[-1]))
    return t, ys, us, itae, dt * np.sum(us[:-1] ** 2)


PLANT4 = ([1.0], np.polynomial.polynomial.polypow([1.0, 20.0], 4)[::-1].tolist())


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    out = tmp_path_factory.mktemp("export") / "ctrl.json"
    assert main(["export", "--design", ",".join(map(str, DESIGN)), "--plant", "1,20,4",
                 "--dt", "0.2", "--out", str(out), "--u-min", "-4.5", "--u-max", "1.2"]) == 0
    return json.loads(out.read_text())


def test_hand_simulation_of_the_file_matches_the_exact_loop(exported):
    exact = evaluate(*DESIGN, plant=Plant(), method="exact")
    _, _, _, itae, energy = hand_loop(exported, PLANT4)
    assert itae == pytest.approx(exact.itae, rel=0.01)
    assert energy == pytest.approx(exact.energy, rel=0.01)
    # ... and the file's own record of the deviation agrees with this hand simulation.
    dev = exported["deviation"]
    assert dev["exact"]["itae"] == pytest.approx(exact.itae, rel=1e-6)
    assert dev["sampled"]["itae"] == pytest.approx(itae, rel=2e-3)
    assert abs(dev["sampled"]["itae_rel"]) < 0.01 and dev["sampled"]["max_abs_dy"] < 0.02
    assert {"itae", "energy", "max_abs_dy", "saturated_fraction"} <= dev["limited"].keys()


def test_integrator_and_dc_gains_are_exact(exported):
    gc = exported["blocks"]["Gc"]["sos"]
    assert gc[-1][3:] == [1.0, -1.0, 0.0] and gc[-1][2] == 0.0  # pole at z = 1, alone
    for name, dc in (("Gp1", 1.0), ("Gp2", 1.0)):
        blk = exported["blocks"][name]
        h = blk["gain"] * np.prod([sum(r[:3]) / sum(r[3:]) for r in blk["sos"]])
        assert h == pytest.approx(dc, rel=1e-9), name
    # Integral gain: (z - 1) Gc(z) at z = 1 equals dt * kp**lam * (ki/kp) * F(0), where
    # F ~ (1 + a/s)**(lam-1) is large but finite at DC: check it against the closed form
    # at a frequency inside the band instead (below).
    for r in gc[:-1]:
        assert np.all(np.abs(np.roots(r[3:])) < 1.0)  # stable sections


# Tustin keeps each factor's response to ~(w dt)**2; the matched map is first order in
# w dt for the factors near Nyquist (6 % on Gp1 at a twentieth of Nyquist, measured).
@pytest.mark.parametrize("disc,tol", [("tustin", 0.02), ("matched", 0.08)])
def test_block_frequency_responses_follow_the_fractional_blocks(disc, tol):
    kp, ki, lam, chi = DESIGN
    dt = 0.2
    c = export_design(*DESIGN, model=Plant(1.0, 20.0, 4.0), dt=dt, discretisation=disc)
    w = np.logspace(-3.5, math.log10(0.05 * math.pi / dt), 40)  # well below Nyquist
    z = np.exp(1j * w * dt)
    s = 1j * w
    exact = {"Gc": (kp + ki / s) ** lam, "Gp1": (20 * s + 1) ** -chi,
             "Gp2": (20 * s + 1) ** -(4 - chi)}
    for name, ref in exact.items():
        got = getattr(c, name).response(z)
        assert np.max(np.abs(got / ref - 1)) < tol, name


def test_actuator_limits_bound_the_input_and_anti_windup_helps():
    c = export_design(0.8, 0.04, 1.4, 0.4, model=Plant(), dt=0.2)
    free = simulate_sampled(c)
    aw = simulate_sampled(c, u_min=-4.2, u_max=1.0)
    raw = simulate_sampled(c, u_min=-4.2, u_max=1.0, anti_windup=False)
    for r in (aw, raw):
        assert r.u.min() >= -4.2 and r.u.max() <= 1.0 and r.saturated > 0.1
    # Limits the loop never reaches change nothing.
    wide = simulate_sampled(c, u_min=-50, u_max=50)
    np.testing.assert_allclose(wide.y, free.y, rtol=1e-9, atol=1e-12)  # rounding only
    # Windup of the clamped loop costs ITAE; the velocity-form rule recovers most of it.
    assert raw.itae > free.itae * 1.02 and aw.itae < raw.itae
    assert abs(aw.itae / free.itae - 1) < 0.01


@pytest.mark.parametrize("argv,words", [
    (["--design", "1,2,3", "--plant", "1,20,4"], "--design takes 4"),
    (["--design", "0.5,0.02,1.2,x", "--plant", "1,20,4"], "CHI = 'x'"),
    (["--design", "0.5,0.02,2.5,0.8", "--plant", "1,20,4"], "lam"),
    (["--design", "0.5,0.02,1.2,0.8", "--plant", "1,-20,4"], "T must be > 0"),
    (["--design", "0.5,0.02,1.2,0.8"], "--plant"),
    (["--design", "0.5,0.02,1.2,0.8", "--plant", "1,20,4", "--u-min", "2", "--u-max", "1"],
     "--u-min must be < --u-max"),
    (["--design", "40,5,1.9,3.9", "--plant", "1,20,4"], "unstable"),
])
def test_cli_bad_input_exits_2(tmp_path, capsys, argv, words):
    rc = main(["export", *argv, "--dt", "0.5", "--out", str(tmp_path / "x.json")])
    err = capsys.readouterr().err
    assert rc == 2 and words in err and err.count("\n") == 1, err
    assert not (tmp_path / "x.json").exists()


def test_cli_reads_a_tune_report(tmp_path, capsys):
    rep = tmp_path / "report.json"
    rep.write_text(json.dumps({"plant": {"K": 2.0, "T": 12.0, "n": 3.6},
                               "chosen": {"kp": 0.3, "ki": 0.012, "lam": 1.1, "chi": 0.8,
                                          "itae": 1.0, "energy": 1.0, "stable": True}}))
    out = tmp_path / "c.json"
    assert main(["export", "--report", str(rep), "--dt", "0.5", "--out", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["model"] == {"K": 2.0, "T": 12.0, "n": 3.6} and doc["dt"] == 0.5
    assert abs(doc["deviation"]["sampled"]["itae_rel"]) < 0.02
    bad = json.loads(rep.read_text())
    bad["plant"]["L"] = 8.0
    rep.write_text(json.dumps(bad))
    assert main(["export", "--report", str(rep), "--dt", "0.5", "--out", str(out)]) == 2
    assert "plant.L" in capsys.readouterr().err
    del bad["chosen"]["ki"]
    rep.write_text(json.dumps(bad))
    assert main(["export", "--report", str(rep), "--dt", "0.5", "--out", str(out)]) == 2
    assert "chosen.ki" in capsys.readouterr().err


def test_a_diverging_sampled_loop_is_reported_not_scored():
    # A sign error in Gc (positive feedback): the sampled loop diverges, and the
    # deviation report refuses it rather than returning a number.
    c = export_design(*DESIGN, model=Plant(), dt=0.5)
    bad = dataclasses.replace(c, Gc=SOSBlock(c.Gc.sos, -c.Gc.gain))
    res = simulate_sampled(bad)
    assert res.itae == math.inf and np.isnan(res.y[-1])
    with pytest.raises(ValueError, match="sampled loop is unstable"):
        deviation_report(bad)
