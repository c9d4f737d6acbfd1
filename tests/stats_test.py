"""Tests of fosp_utils.stats against hand-computable cases."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats as sps

from fosp_utils import stats
from fosp_utils.stats import Box, Normalisation, RunFront


def test_hypervolume_of_a_two_point_front():
    # Points (1, 3) and (2, 1), reference (4, 4): union of [1,4]x[3,4] (area 3)
    # and [2,4]x[1,4] (area 6) minus their overlap [2,4]x[3,4] (area 2) = 7.
    assert stats.hypervolume([[1.0, 3.0], [2.0, 1.0]], [4.0, 4.0]) == pytest.approx(7.0)
    # Unstable rows are ignored; a point beyond the reference adds nothing.
    F = [[1.0, 3.0], [2.0, 1.0], [np.inf, np.inf], [5.0, 0.5]]
    assert stats.hypervolume(F, [4.0, 4.0]) == pytest.approx(7.0)
    assert stats.hypervolume(np.empty((0, 2)), [1.0, 1.0]) == 0.0


def test_normalisation_and_box():
    norm = Normalisation((10.0, 100.0), (20.0, 300.0))
    assert norm.apply([[15.0, 200.0], [np.inf, np.inf]]).tolist() == [[0.5, 0.5]]
    # In normalised units, (0.5, 0.5) with ref (1.1, 1.1) dominates 0.6 * 0.6.
    assert stats.hypervolume([[15.0, 200.0]], (1.1, 1.1), norm) == pytest.approx(0.36)
    lognorm = Normalisation((1.0, 1.0), (3.0, 3.0), log=True)
    assert lognorm.apply([[100.0, 1000.0]]).tolist() == [[0.5, 1.0]]
    box = Box((0.0, 0.0), (4.0, 2.0))
    # (1, 1) dominates [1,4]x[1,2] = 3 of the box's 8; (5, 0) is outside in J1.
    assert box.hypervolume([[1.0, 1.0], [5.0, 0.0]]) == pytest.approx(3.0 / 8.0)
    with pytest.raises(ValueError, match="corner > ideal"):
        Box((0.0, 0.0), (0.0, 1.0))


def test_shared_normalisation_over_all_chi():
    runs = [RunFront(0.2, 0, np.array([[1.0, 4.0], [2.0, 2.0]])),
            RunFront(1.0, 0, np.array([[3.0, 3.0], [np.inf, np.inf]])),
            RunFront(1.0, 1, np.array([[4.0, 1.0]]))]
    tab = stats.hypervolume_table(runs, log=False)
    assert tab.norm.lo == (1.0, 1.0) and tab.norm.hi == (4.0, 4.0)  # pooled over chi
    # run (1.0, 1): point (4, 1) -> normalised (1, 0), ref 1.1: 0.1 * 1.1
    assert tab.hv[2] == pytest.approx(0.11)
    # one scale for all: a run that dominates another has the larger HV
    assert tab.hv[0] > tab.hv[1]
    assert set(tab.by_chi()) == {0.2, 1.0} and len(tab.by_chi()[1.0]) == 2
    assert tab.box.ideal == (1.0, 1.0)


def test_a12_hand_cases():
    assert stats.a12([5, 6, 7], [1, 2, 3]) == 1.0  # disjoint samples
    assert stats.a12([1, 2, 3], [5, 6, 7]) == 0.0
    assert stats.a12([1, 2], [1, 2]) == 0.5
    # x = [1, 3], y = [2]: one win, one loss -> 0.5; x = [2, 3], y = [2]: 0.5 tie + 1 win
    assert stats.a12([1, 3], [2]) == 0.5
    assert stats.a12([2, 3], [2]) == 0.75


def test_holm_on_known_p_values():
    # sorted 0.005, 0.01, 0.03, 0.04 times 4, 3, 2, 1 = 0.02, 0.03, 0.06, 0.04;
    # the running maximum makes the last 0.06.
    assert np.allclose(stats.holm([0.01, 0.04, 0.03, 0.005]), [0.03, 0.06, 0.06, 0.02])
    assert np.allclose(stats.holm([0.5, 0.9]), [1.0, 1.0])  # capped at 1
    with pytest.raises(ValueError, match="probabilities"):
        stats.holm([0.1, 1.5])


def test_group_tests_match_scipy_and_detect_a_shift():
    rng = np.random.default_rng(0)
    groups = {0.2: rng.normal(1.0, 0.1, 21), 1.0: rng.normal(0.0, 0.1, 21),
              1.8: rng.normal(0.0, 0.1, 21)}
    H, p = stats.kruskal(groups)
    ref = sps.kruskal(*groups.values())
    assert (H, p) == (ref.statistic, ref.pvalue) and p < 1e-6
    rows = {(r.chi_a, r.chi_b): r for r in stats.pairwise_mannwhitney(groups)}
    assert set(rows) == {(0.2, 1.0), (0.2, 1.8), (1.0, 1.8)}
    assert rows[(0.2, 1.0)].a12 == 1.0 and rows[(0.2, 1.0)].p_holm < 1e-6
    assert rows[(1.0, 1.8)].p_holm > 0.05
    raw = [r.p for r in stats.pairwise_mannwhitney(groups)]
    assert np.allclose([r.p_holm for r in stats.pairwise_mannwhitney(groups)], stats.holm(raw))
    assert stats.kruskal({1: [1.0, 1.0], 2: [1.0, 1.0]}) == (0.0, 1.0)


def test_median_attainment_surface():
    # Three runs at one chi: the 50% surface is attained by at least 2 of 3.
    runs = [RunFront(0.4, 0, np.array([[1.0, 3.0], [3.0, 1.0]])),
            RunFront(0.4, 1, np.array([[2.0, 2.0]])),
            RunFront(0.4, 2, np.array([[4.0, 4.0]]))]
    surf = stats.attainment_surfaces(runs, 50.0)[0.4]
    # (2, 3): run 0 via (1, 3) and run 1 via (2, 2); (3, 2): run 0 via (3, 1), run 1.
    assert surf.tolist() == [[2.0, 3.0], [3.0, 2.0]]
    with pytest.raises(ValueError, match="no finite point"):
        stats.attainment_surfaces(runs + [RunFront(0.4, 3, np.full((1, 2), np.inf))])


def test_summary_table_ranks_by_median():
    runs = [RunFront(c, k, np.array([[1.0 + d, 1.0 + d]]))
            for c, d in ((0.2, 0.0), (1.0, 0.5), (1.8, 1.0)) for k in range(3)]
    runs.append(RunFront(1.8, 3, np.array([[0.5, 0.5]])))
    tab = stats.hypervolume_table(runs, log=False)
    rows = stats.summary_table(tab)
    assert [r["chi"] for r in rows] == [0.2, 1.0, 1.8]
    assert [r["rank"] for r in rows] == [1, 2, 3]
    assert rows[2]["n"] == 4 and rows[0]["iqr"] == 0.0
    text = stats.format_summary(rows)
    assert text.splitlines()[0].split() == ["chi", "n", "median", "HV", "IQR", "rank"]
    assert len(text.splitlines()) == 4


# ------------------------------------------------- archive vs returned set, matched energy


def test_best_itae_at_energy_hand_case():
    F = [[3.0, 1.0], [1.0, 5.0], [2.0, 5.0], [np.inf, np.inf], [0.5, 8.0]]
    got = stats.best_itae_at_energy(F, [0.9, 1.0, 4.9, 5.0, 7.0, 8.0, 100.0])
    assert got.tolist() == [np.inf, 3.0, 3.0, 1.0, 1.0, 0.5, 0.5]
    assert stats.best_itae_at_energy(np.full((1, 2), np.inf), [1.0]).tolist() == [np.inf]
    with pytest.raises(ValueError, match="budgets"):
        stats.best_itae_at_energy(F, [[1.0]])


def test_matched_energy_on_hand_made_fronts():
    # chi = 1: ITAE 10 at energy 1, 5 at energy 3. chi = 0.6: 12 and 4.
    # Identical seeds: +20 % at budget 1, -20 % at budget 3, with an interval
    # of zero width since every resample is the same.
    runs = [RunFront(1.0, k, np.array([[10.0, 1.0], [5.0, 3.0]])) for k in range(5)]
    runs += [RunFront(0.6, k, np.array([[12.0, 1.0], [4.0, 3.0]])) for k in range(5)]
    me = stats.matched_energy(runs, [3.0, 1.0], n_boot=200)
    assert me.budgets.tolist() == [1.0, 3.0]
    assert np.allclose(me.gap[0.6], [20.0, -20.0])
    assert np.allclose(me.lo[0.6], me.gap[0.6]) and np.allclose(me.hi[0.6], me.gap[0.6])
    assert np.all(me.gap[1.0] == 0) and np.all(me.lo[1.0] == 0)


def test_matched_energy_median_and_bootstrap_over_seeds():
    rng = np.random.default_rng(1)
    a = rng.uniform(9.0, 11.0, 21)   # chi = 1: one point per run at energy 1
    b = rng.uniform(7.0, 9.0, 21)    # chi = 1.4: clearly smaller ITAE
    runs = [RunFront(1.0, k, np.array([[v, 1.0]])) for k, v in enumerate(a)]
    runs += [RunFront(1.4, k, np.array([[v, 1.0]])) for k, v in enumerate(b)]
    me = stats.matched_energy(runs, [2.0], seed=3)
    want = 100 * (np.median(b) / np.median(a) - 1)
    assert me.gap[1.4][0] == pytest.approx(want)
    assert me.lo[1.4][0] < want < me.hi[1.4][0] < 0
    # a slow, plain bootstrap of the same statistic gives a similar interval
    r2 = np.random.default_rng(7)
    g = [100 * (np.median(r2.choice(b, 21)) / np.median(r2.choice(a, 21)) - 1) for _ in range(4000)]
    assert me.lo[1.4][0] == pytest.approx(np.percentile(g, 2.5), abs=1.5)
    assert me.hi[1.4][0] == pytest.approx(np.percentile(g, 97.5), abs=1.5)
    again = stats.matched_energy(runs, [2.0], seed=3)
    assert again.lo[1.4][0] == me.lo[1.4][0]  # seeded: reproducible
    with pytest.raises(ValueError, match="reference"):
        stats.matched_energy(runs, [2.0], reference=0.8)


def test_trim_table_counts_what_the_trim_removed():
    box = Box((0.0, 0.0), (4.0, 4.0))
    arch = [RunFront(0.6, 0, np.array([[1.0, 3.0], [2.0, 2.0], [3.0, 1.0], [0.5, 9.0]])),
            RunFront(0.6, 1, np.array([[1.0, 3.0], [3.0, 1.0]]))]
    front = [RunFront(0.6, 0, np.array([[1.0, 3.0], [3.0, 1.0]])),
             RunFront(0.6, 1, np.array([[1.0, 3.0], [3.0, 1.0]]))]
    hvf = [box.hypervolume(r.F) for r in front]
    hva = [box.hypervolume(r.F) for r in arch]
    # Run 0 in the 4 x 4 box: the archive's staircase (1,3), (2,2), (3,1)
    # covers 3*1 + 2*1 + 1*1 = 6 of 16; the front's (1,3), (3,1) covers 3 + 1*2 = 5.
    assert hva[0] == pytest.approx(6 / 16) and hvf[0] == pytest.approx(5 / 16)
    (row,) = stats.trim_table(front, arch, {"box": hvf}, {"box": hva}, {"box": box})
    assert row["points_front"] == 2 and row["points_archive"] == 3.0  # median of 4 and 2
    assert row["reach_front"] == 3.0 and row["reach_archive"] == 6.0  # median of 9 and 3
    assert row["in_box_front"] == 2 and row["in_box_archive"] == 2.5
    assert row["share_box"] == pytest.approx(np.median([5 / 6, 1.0]))
    assert row["iqr_box_front"] == 0.0 and row["iqr_box_archive"] > 0
    with pytest.raises(ValueError, match="same runs"):
        stats.trim_table(front[::-1], arch, {"box": hvf}, {"box": hva})
