"""Identification from a step test: oracle responses, recovery, honest errors, bad input."""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import mpmath as mp
import numpy as np
import pytest

from fosp_utils.__main__ import main
from fosp_utils.identify import identify, step_response

ROOT = Path(__file__).resolve().parent.parent


def oracle_step(t, K, T, n, L, t0, A, y0):
    """The gamma-law step response at 30 digits, independently of scipy."""
    mp.mp.dps = 30
    out = []
    for ti in t:
        x = max(ti - t0 - L, 0.0) / T
        p = mp.gammainc(n, 0, x, regularized=True) if x > 0 else mp.mpf(0)
        out.append(float(y0 + K * A * p))
    return np.array(out)


def synthetic(K, T, n, L, *, t0=20.0, A=1.5, y0=3.0, dt=0.5, t_end=300.0, noise=0.0, seed=0,
              u0=0.5):
    t = np.arange(0.0, t_end + dt / 2, dt)
    u = np.where(t >= t0, u0 + A, u0)
    y = oracle_step(t, K, T, n, L, t0, A, y0)
    y = y + np.random.default_rng(seed).normal(0.0, noise, t.size)
    return t, u, y


def test_model_response_matches_mpmath_and_integer_closed_form():
    t = np.linspace(0, 200, 41)
    np.testing.assert_allclose(step_response(t, 2.0, 12.0, 3.6, 8.0, 20.0, 1.5, 4.0),
                               oracle_step(t, 2.0, 12.0, 3.6, 8.0, 20.0, 1.5, 4.0),
                               rtol=1e-13, atol=1e-13)
    x = t / 10.0  # n = 3: 1 - exp(-x)(1 + x + x^2/2)
    np.testing.assert_allclose(step_response(t, 1.0, 10.0, 3.0),
                               1 - np.exp(-x) * (1 + x + x**2 / 2), atol=1e-14)


@pytest.mark.parametrize("K,T,n,L,A,delay", [
    (2.0, 12.0, 3.6, 8.0, 1.5, True),
    (-0.7, 30.0, 1.5, 0.0, 2.0, False),
    (1.0, 20.0, 4.0, 3.0, -1.0, True),   # the paper's plant, negative step
    (3.0, 5.0, 6.3, 12.0, 0.2, True),
    (0.5, 40.0, 0.6, 0.0, 4.0, False),   # order below 1
])
def test_noise_free_data_give_the_plant_back(K, T, n, L, A, delay):
    t, u, y = synthetic(K, T, n, L, A=A, t_end=max(300.0, 12 * n * T + L))
    r = identify(t, u, y, delay=delay)
    np.testing.assert_allclose([r.K, r.T, r.n, r.L], [K, T, n, L], rtol=1e-6, atol=1e-6)
    assert r.rms < 1e-9 and r.u_step == pytest.approx(A) and r.t0 == 20.0


SEEDS = range(8)


@pytest.mark.parametrize("seed", SEEDS)
def test_noisy_estimates_lie_within_three_standard_errors(seed):
    true = {"K": 2.0, "T": 12.0, "n": 3.6, "L": 8.0}
    t, u, y = synthetic(**true, noise=0.02, seed=100 + seed)
    r = identify(t, u, y)
    for k, v in true.items():
        se = getattr(r, f"{k}_se")
        assert abs(getattr(r, k) - v) < 3 * se, (k, getattr(r, k), v, se)
    assert r.rms == pytest.approx(0.02, rel=0.15)


def test_standard_errors_are_honest_by_monte_carlo():
    """The spread of the estimates over noise draws matches the reported se."""
    true = {"K": 2.0, "T": 12.0, "n": 3.6, "L": 8.0}
    t, u, y_clean = synthetic(**true)
    rng = np.random.default_rng(7)
    est, ses, corr_nt = [], [], []
    for _ in range(120):
        r = identify(t, u, y_clean + rng.normal(0.0, 0.02, t.size))
        est.append([r.K, r.T, r.n, r.L])
        ses.append([r.K_se, r.T_se, r.n_se, r.L_se])
        corr_nt.append(r.corr["T,n"])
    est, ses = np.array(est), np.array(ses)
    ratio = est.std(axis=0, ddof=1) / ses.mean(axis=0)
    # 120 draws: the sample std is known to ~7 %; allow 25 %.
    assert np.all((ratio > 0.75) & (ratio < 1.25)), ratio
    # The unbiasedness of the fit, to within the Monte Carlo error of the mean.
    bias = (est.mean(axis=0) - [2.0, 12.0, 3.6, 8.0]) / (ses.mean(axis=0) / math.sqrt(120))
    assert np.all(np.abs(bias) < 4), bias
    # n and T trade against each other: the reported correlation is the observed one.
    observed = np.corrcoef(est[:, 1], est[:, 2])[0, 1]
    assert observed < -0.9 and abs(np.mean(corr_nt) - observed) < 0.05


def test_noise_on_u_enters_the_gain_error():
    """A noisy recorded u makes the step amplitude, hence K, uncertain; K_se says so."""
    t, u_clean, y_clean = synthetic(-3.0, 40.0, 2.2, 15.0, t_end=900.0)
    rng = np.random.default_rng(11)
    K, K_se = [], []
    for _ in range(60):
        r = identify(t, u_clean + rng.normal(0.0, 0.01, t.size),
                     y_clean + rng.normal(0.0, 0.01, t.size))
        K.append(r.K)
        K_se.append(r.K_se)
    ratio = np.std(K, ddof=1) / np.mean(K_se)
    assert 0.7 < ratio < 1.35, ratio


@pytest.mark.parametrize("K,T,n,L,t_end", [
    (1.0, 5.0, 3.0, 50.0, 300.0),   # dead time dominant
    (1.0, 2.0, 12.0, 0.0, 200.0),   # high order, fitted with a free dead time
    (1.0, 20.0, 4.0, 0.0, 120.0),   # record ends before the response settles
])
def test_hard_cases_lie_within_three_standard_errors(K, T, n, L, t_end):
    for seed in range(3):
        t, u, y = synthetic(K, T, n, L, t_end=t_end, noise=0.01, seed=seed)
        r = identify(t, u, y)
        for k, v in {"K": K, "T": T, "n": n, "L": L}.items():
            assert abs(getattr(r, k) - v) < 3 * getattr(r, f"{k}_se"), (k, seed)


def test_record_ending_early_and_starting_at_the_step():
    # One sample before the step, the record ending at ~90 % of the response.
    t, u, y = synthetic(1.0, 20.0, 4.0, 0.0, t0=0.5, t_end=130.0, noise=0.005, seed=3)
    r = identify(t, u, y, delay=False)
    assert abs(r.n - 4.0) < 3 * r.n_se and abs(r.T - 20.0) < 3 * r.T_se


# ---------------------------------------------------------------- bad input


def good():
    return synthetic(2.0, 12.0, 3.6, 8.0, noise=0.02, seed=1)


@pytest.mark.parametrize("edit,words", [
    (lambda t, u, y: (t[:8], u[:8], y[:8]), "too few rows"),
    (lambda t, u, y: (np.r_[t[:5], t[4], t[6:]], u, y), "strictly increasing"),
    (lambda t, u, y: (t, u, np.r_[y[:7], np.nan, y[8:]]), "NaN"),
    (lambda t, u, y: (t, np.full_like(u, 0.5), y), "flat"),
    (lambda t, u, y: (t, t / 100.0, y), "no single step"),
    (lambda t, u, y: (t, np.where((t > 20) & (t < 150), 1.0, 0.0), y), "no single step"),
    (lambda t, u, y: (t, u, np.random.default_rng(0).normal(0, 0.02, t.size)),
     "did not converge"),
    (lambda t, u, y: (t, u, y[:-1]), "same length"),
])
def test_bad_input_names_the_problem(edit, words):
    with pytest.raises(ValueError, match=words):
        identify(*edit(*good()))


def write_csv(path, header, rows):
    path.write_text(header + "\n" + "\n".join(",".join(map(str, r)) for r in rows) + "\n")
    return str(path)


@pytest.mark.parametrize("header,mutate,words", [
    ("t,y", lambda r: [x[::2] for x in r], "missing column 'u'"),
    ("t,u,y", lambda r: r[:5], "too few rows"),
    ("t,u,y", lambda r: [r[1], r[0], *r[2:]], "strictly increasing"),
    ("t,u,y", lambda r: [*r[:9], [r[9][0], r[9][1], "nan"], *r[10:]], "NaN"),
    ("t,u,y", lambda r: [*r[:9], [r[9][0], r[9][1], ""], *r[10:]], "NaN or missing"),
    ("t,u,y", lambda r: [[a, 0.5, c] for a, _, c in r], "flat"),
    ("t,u,y", lambda r: [[a, a, c] for a, _, c in r], "no single step"),
    ("t,u,y", lambda r: [[a, b, 1.0] for a, b, _ in r[:3]] + [[a, b, 1.0 + 1e-3 * (i % 2)]
                          for i, (a, b, _) in enumerate(r[3:])], "did not converge"),
])
def test_cli_bad_input_exits_2_with_one_line(tmp_path, capsys, header, mutate, words):
    t, u, y = good()
    rows = mutate([list(r) for r in zip(t, u, y, strict=True)])
    path = write_csv(tmp_path / "d.csv", header, rows)
    assert main(["identify", path]) == 2
    err = capsys.readouterr().err
    assert words in err and err.count("\n") == 1, err


def test_cli_on_the_shipped_step_test(tmp_path, capsys):
    """The shipped data are what the script makes, and give its plant back."""
    spec = importlib.util.spec_from_file_location("mst", ROOT / "tools" / "make_step_test.py")
    mst = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mst)
    mst.make(tmp_path / "again.csv")
    assert (tmp_path / "again.csv").read_bytes() == (ROOT / "data" / "step_test.csv").read_bytes()
    png = tmp_path / "fit.png"
    assert main(["identify", str(ROOT / "data" / "step_test.csv"), "--plot", str(png)]) == 0
    out = json.loads(capsys.readouterr().out)
    for k, v in {"K": mst.K, "T": mst.T, "n": mst.N, "L": mst.L}.items():
        assert abs(out[k] - v) < 3 * out[f"{k}_se"], (k, out[k], out[f"{k}_se"])
    assert {"K_se", "T_se", "n_se", "L_se", "rms"} <= out.keys()
    assert png.stat().st_size > 10_000
    assert main(["identify", str(ROOT / "data" / "step_test.csv"), "--no-delay"]) == 0
    nd = json.loads(capsys.readouterr().out)
    assert nd["L"] == 0.0 and nd["L_se"] == 0.0
