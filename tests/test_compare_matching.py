"""Tests of the reference data, the 3-D listing, the one-to-one assignment and the line score."""

from __future__ import annotations

import itertools
import math
from types import SimpleNamespace

import numpy as np
import pytest

from cavityrom.compare import (
    MEASURED_LINES_HZ,
    PAPER_TABLE2_HZ,
    UNMATCHED,
    assign_one_to_one,
    assignment_cost,
    compare_table2,
    line_score,
    listing_3d,
    match_table2,
)
from cavityrom.compare.matching import TIE_TOL
from cavityrom.errors import InputError

#: the small cavity's mid-fixed candidates (stored baseline run): every one lies above every
#: paper entry, so the summed |ln f| of every permutation is the same; the 3-D twins are listed
#: twice with one frequency, as listing_3d gives them
SMALL_MID_FIXED_HZ = [1146.856680037993, 619.9534686326873, 619.9534686326873,
                      593.6992445253296, 593.6992445253296, 1210.245313241739]


def _mode(bc, n, i, f, family):
    return SimpleNamespace(bc=bc, harmonic=n, index=i, frequency_hz=f, family=family)


def _greedy_closest_pair(paper, computed):
    """The rule the Hungarian algorithm replaces: repeatedly take the globally closest free pair."""
    pairs = sorted((abs(math.log(p / c)), i, j) for i, p in enumerate(paper) for j, c in enumerate(computed))
    out, used_i, used_j = [UNMATCHED] * len(paper), set(), set()
    for _, i, j in pairs:
        if i not in used_i and j not in used_j:
            out[i] = j
            used_i.add(i)
            used_j.add(j)
    return out


def _brute_force_min_cost(paper, computed):
    """Exhaustive minimum of sum |ln p - ln c| over all injections paper -> computed."""
    return min(c for c, _, _ in _brute_force_costs(paper, computed))


def _brute_force_costs(paper, computed):
    """(sum |ln p - ln c|, sum (ln p - ln c)**2, injection) for every injection."""
    out = []
    for perm in itertools.permutations(range(len(computed)), len(paper)):
        d = [math.log(p / computed[j]) for p, j in zip(paper, perm)]
        out.append((sum(abs(x) for x in d), sum(x * x for x in d), perm))
    return out


def test_reference_table_transcribed():
    """Oracle: the paper's Table 2 and Section 5 text (24 entries, 7 lines, 3 free-free zeros,
    largest entry 342.29 Hz, fixed-fixed mode 3/4 in the table's unsorted order)."""
    assert sum(len(v) for v in PAPER_TABLE2_HZ.values()) == 24
    assert PAPER_TABLE2_HZ["free-free"].count(0.0) == 3
    assert PAPER_TABLE2_HZ["fixed-fixed"][2:4] == (200.68, 200.47)
    assert PAPER_TABLE2_HZ["mid-fixed"][5] == 147.42
    assert max(max(v) for v in PAPER_TABLE2_HZ.values()) == 342.29
    assert MEASURED_LINES_HZ == (20.332, 40.698, 46.077, 60.012, 124.664, 137.843, 300.088)


def test_listing_doubles_n_ge_1_and_zeroes_rigid_modes():
    """Oracle: 3-D multiplicity — every n >= 1 Fourier mode is a 3-D pair, n = 0 single; rigid
    modes (whatever tiny number the solver returned) are listed as exactly 0 Hz, sorted first."""
    modes = [
        _mode("free-free", 0, 0, 3e-6, "rigid"), _mode("free-free", 0, 1, 2e-6, "rigid"),
        _mode("free-free", 1, 0, 1e-6, "rigid"), _mode("free-free", 1, 1, 4e-6, "rigid"),
        _mode("free-free", 1, 2, 48.0, "bending"), _mode("free-free", 0, 2, 30.0, "torsional"),
        _mode("fixed-free", 1, 0, 9.0, "bending"),
    ]
    lst = listing_3d(modes, "free-free")
    assert [e.frequency_hz for e in lst] == [0.0] * 6 + [30.0, 48.0, 48.0]
    assert sum(e.is_rigid for e in lst) == 6
    assert [(e.harmonic, e.copy) for e in lst[-2:]] == [(1, 0), (1, 1)]


def test_hungarian_beats_greedy_on_crafted_case():
    """Oracle: exhaustive enumeration of all injections. Paper [10, 11.5], computed [11, 13]:
    the closest pair first (11.5 <-> 11) forces 10 <-> 13 (total 0.307); the optimum is
    10 <-> 11, 11.5 <-> 13 (total 0.218). Nearest-mode matching would give both entries 11 Hz."""
    paper, computed = [10.0, 11.5], [11.0, 13.0]
    greedy = _greedy_closest_pair(paper, computed)
    assert greedy == [1, 0]
    got = assign_one_to_one(paper, computed)
    assert list(got) == [0, 1]
    assert assignment_cost(paper, computed, got) == pytest.approx(_brute_force_min_cost(paper, computed), abs=1e-12)
    assert assignment_cost(paper, computed, got) < assignment_cost(paper, computed, greedy) - 0.08
    nearest = [int(np.argmin([abs(math.log(p / c)) for c in computed])) for p in paper]
    assert nearest == [0, 0]  # not one-to-one


def test_hungarian_optimal_on_random_cases():
    """Oracle: exhaustive enumeration; the assignment is injective and its cost is the minimum
    (to TIE_TOL, what the tie-break may give up by construction)."""
    rng = np.random.default_rng(7)
    for _ in range(30):
        paper = list(np.exp(rng.uniform(0, 5, 4)))
        computed = list(np.exp(rng.uniform(0, 5, 6)))
        a = assign_one_to_one(paper, computed)
        assert len(set(a.tolist())) == len(paper) and UNMATCHED not in a
        assert assignment_cost(paper, computed, a) == pytest.approx(
            _brute_force_min_cost(paper, computed), rel=0, abs=TIE_TOL)


def test_tie_all_above_takes_the_order_preserving_assignment():
    """Oracles: exhaustive enumeration and the rearrangement inequality. The small cavity's
    mid-fixed column, every mode above every paper entry: all 720 injections of these six modes
    cost the same sum |ln f| (to 1e-12), so the tie is real; the least sum ln(f_p/f_c)**2 over
    them is the order-preserving pairing (lowest paper entry with the lowest mode), and that is
    the answer whatever order the candidates come in (it used to follow the last bits:
    1146.86 Hz and 593.70 Hz swapped between paper modes 1 and 3 on another machine)."""
    paper = PAPER_TABLE2_HZ["mid-fixed"]
    costs = _brute_force_costs(paper, SMALL_MID_FIXED_HZ)
    assert max(c for c, _, _ in costs) - min(c for c, _, _ in costs) < 1e-12
    least_s = min(s for _, s, _ in costs)
    expected = [593.6992445253296, 593.6992445253296, 619.9534686326873, 619.9534686326873,
                1146.856680037993, 1210.245313241739]
    assert [SMALL_MID_FIXED_HZ[j] for j in min(costs, key=lambda t: t[1])[2]] == expected
    rng = np.random.default_rng(3)
    for _ in range(10):
        computed = list(rng.permutation(SMALL_MID_FIXED_HZ))
        a = assign_one_to_one(paper, computed)
        assert [computed[j] for j in a] == expected
        d = np.log(np.asarray(paper) / np.take(computed, a))
        assert float(np.sum(d * d)) == pytest.approx(least_s, rel=1e-12)
    # paper entries out of order (fixed-fixed lists 200.68 before 200.47): order by frequency
    a = assign_one_to_one([82.049, 200.68, 200.47], [1069.07, 968.9, 1010.45])
    assert a.tolist() == [1, 0, 2]


def test_twin_copies_are_taken_in_order():
    """Oracle: the order-preserving rule. Two paper entries below one 3-D pair (two candidates
    of exactly one frequency): the lower entry takes the first copy, in any input order of
    the entries."""
    assert assign_one_to_one([8.64908, 8.81699], [185.3, 185.3, 792.6]).tolist() == [0, 1]
    assert assign_one_to_one([8.81699, 8.64908], [185.3, 185.3, 792.6]).tolist() == [1, 0]


def test_noise_of_1e_11_never_changes_the_assignment():
    """Oracle: the unperturbed assignment. Relative noise of 1e-11 on every distinct computed
    frequency (3-D twins share theirs: they are one Fourier mode), ten fixed seeds, on the tied
    small-cavity column and on 20 random columns: the assignment is the unperturbed one."""
    rng = np.random.default_rng(11)
    cases = [(list(PAPER_TABLE2_HZ["mid-fixed"]), SMALL_MID_FIXED_HZ)]
    cases += [(list(np.exp(rng.uniform(0, 5, 4))), list(np.exp(rng.uniform(0, 5, 6))))
              for _ in range(20)]
    for paper, computed in cases:
        base = assign_one_to_one(paper, computed).tolist()
        distinct, inverse = np.unique(computed, return_inverse=True)
        for seed in range(10):
            noise = 1 + 1e-11 * np.random.default_rng(seed).standard_normal(distinct.size)
            assert assign_one_to_one(paper, (distinct * noise)[inverse]).tolist() == base


def test_clear_primary_optimum_beats_a_better_secondary_cost():
    """Oracle: exhaustive enumeration. Paper [19, 21], computed [11, 22, 35]: 19 -> 11, 21 -> 22
    has the least sum |ln f| (0.593); 19 -> 22, 21 -> 35 has the least sum of squares (0.282
    against 0.301) but costs 0.657. The primary gap (0.064) is far above TIE_TOL, so the
    primary optimum must win."""
    paper, computed = [19.0, 21.0], [11.0, 22.0, 35.0]
    costs = _brute_force_costs(paper, computed)
    by_p, by_s = min(costs), min(costs, key=lambda t: t[1])
    assert by_p[2] == (0, 1) and by_s[2] == (1, 2) and by_s[0] - by_p[0] > 1e4 * TIE_TOL
    assert assign_one_to_one(paper, computed).tolist() == [0, 1]


def test_zeros_match_rigid_modes_only():
    """Oracle: a zero has no log; paper zeros must take rigid modes even when an elastic mode is
    very low (0.01 Hz), and no non-zero entry may take a rigid mode; surplus zeros stay unmatched."""
    computed = [0.0, 0.01, 0.0, 40.0]
    rigid = [True, False, True, False]
    a = assign_one_to_one([0.0, 0.0, 0.0, 45.0], computed, rigid)
    assert list(a[:2]) == [0, 2] and a[2] == UNMATCHED and a[3] == 3
    b = assign_one_to_one([0.02, 50.0], computed, rigid)
    assert sorted(b.tolist()) == [1, 3]
    with pytest.raises(InputError, match="paper_hz"):
        assign_one_to_one([-1.0], computed)


def test_match_table2_rows_and_relative_difference():
    """Oracle: hand computation. A fixed-free spectrum 10 % above the paper's 6 entries: every
    entry gets its own mode and relative_difference = +0.10; the pair 8.649/8.817 takes both 3-D
    copies of one bending mode."""
    paper = PAPER_TABLE2_HZ["fixed-free"]
    modes = [_mode("fixed-free", 1, 0, 1.1 * paper[0], "bending"),
             _mode("fixed-free", 0, 0, 1.1 * paper[2], "torsional"),
             _mode("fixed-free", 0, 1, 1.1 * paper[3], "longitudinal"),
             _mode("fixed-free", 1, 1, 1.1 * paper[4], "bending"),
             _mode("fixed-free", 0, 2, 1.1 * paper[5], "torsional"),
             _mode("fixed-free", 0, 3, 500.0, "longitudinal")]
    rows = match_table2(modes, ["fixed-free"], fmax_hz=376.0)
    assert [r.paper_mode for r in rows] == [1, 2, 3, 4, 5, 6]
    assert [(r.harmonic, r.copy) for r in rows[:2]] == [(1, 0), (1, 1)]
    assert rows[1].relative_difference == pytest.approx(paper[0] * 1.1 / paper[1] - 1)
    assert [r.relative_difference for r in rows[2:]] == pytest.approx([0.1] * 4)
    assert [r.family for r in rows[2:]] == ["torsional", "longitudinal", "bending", "torsional"]


def test_line_score_is_chance_normalised():
    """Oracle: a spectrum that contains every line exactly scores 0 with all lines close; a
    spectrum of 30 log-uniformly spaced modes (no relation to the lines) scores near chance,
    within 0.5..1.6; the chance value of a geometric grid with ratio q is ~ ln(q)/4."""
    exact = line_score("x", list(MEASURED_LINES_HZ) + [500.0])
    assert exact.score == 0 and exact.close_lines == 7
    grid = np.geomspace(10, 400, 30)
    s = line_score("grid", grid)
    q = grid[1] / grid[0]
    assert s.chance_log_distance == pytest.approx(math.log(q) / 4, rel=0.05)
    assert 0.5 < s.score < 1.6
    assert exact.p_value < 1e-3 and 0.02 < s.p_value < 0.98


def test_compare_table2_verdict_follows_the_numbers():
    """Oracle: constructed spectra. A mid-fixed spectrum holding the measured lines (±1 %) and
    other supports offset by a factor 1.25 from them: the verdict must name mid-fixed as best
    and better than chance (p < 0.05); swapping the roles makes it disagree with the paper."""
    def spectra(best):
        modes = []
        for bc in PAPER_TABLE2_HZ:
            factor = 1.01 if bc == best else 1.25
            modes.append(_mode(bc, 0, 0, 0.0, "rigid"))
            modes += [_mode(bc, 0, i + 1, factor * f, "longitudinal") for i, f in enumerate(MEASURED_LINES_HZ)]
        return modes

    cmp = compare_table2(spectra("mid-fixed"), fmax_hz=376.0)
    assert cmp.verdict.best_support == "mid-fixed" and cmp.verdict.agrees_with_paper
    assert cmp.verdict.better_than_chance
    assert "ranks first, as the paper claims" in cmp.verdict.text
    cmp = compare_table2(spectra("fixed-free"), fmax_hz=376.0)
    assert cmp.verdict.best_support == "fixed-free" and not cmp.verdict.agrees_with_paper
    assert "not mid-fixed as the paper claims" in cmp.verdict.text
    assert len(cmp.rows) == 24


def test_unmatched_entries_round_trip(tmp_path):
    """Oracle: counting. A fixed-fixed spectrum of only 2 elastic modes (one n = 1 pair in 3-D
    plus one n = 0 mode = 3 entries) can serve 3 of the 6 paper entries; the other 3 stay
    unmatched (NaN in memory, empty cells in table2.csv, NaN again after save/load)."""
    modes = [_mode("fixed-fixed", 1, 1, 90.0, "bending"), _mode("fixed-fixed", 0, 1, 300.0, "longitudinal")]
    cmp = compare_table2(modes, supports=("fixed-fixed",), fmax_hz=376.0)
    matched = [r for r in cmp.rows if not math.isnan(r.computed_hz)]
    assert len(matched) == 3 and {r.paper_hz for r in matched} == {82.049, 85.962, 299.59}
    cmp.save(tmp_path)
    lines = (tmp_path / "table2.csv").read_text().splitlines()
    assert sum(line.endswith(",,,,") for line in lines[1:]) == 3
    back = type(cmp).load(tmp_path)
    assert sum(math.isnan(r.computed_hz) for r in back.rows) == 3
    assert back.verdict.text == cmp.verdict.text


def test_near_tie_is_flagged():
    """Oracle: hand computation on a log axis. Paper 200.68 and 200.47 Hz lie between 160 and
    250 Hz (|ln(200.5/160)| = 0.226, |ln(250/200.5)| = 0.221): each takes one, and the other mode
    is named as a near tie (within 0.02); entries with one clearly nearest mode get no tie."""
    freqs = [82.0, 86.0, 160.0, 250.0, 300.0, 342.0]
    modes = [_mode("fixed-fixed", 0, i + 1, f, "longitudinal") for i, f in enumerate(freqs)]
    rows = match_table2(modes, ["fixed-fixed"], fmax_hz=376.0)
    assert [r.computed_hz for r in rows] == [82.0, 86.0, 250.0, 160.0, 300.0, 342.0]
    assert [r.near_tie_hz for r in rows[2:4]] == [160.0, 250.0]
    assert all(math.isnan(r.near_tie_hz) for r in rows[:2] + rows[4:])


def test_verdict_p_value_corrects_for_the_best_of_several_supports():
    """Oracles: the max-statistic correction on one set of random lines. Four identical spectra
    are one test, so the corrected p equals the single p; for four different spectra it lies
    between the best support's own p and the union bound (sum of the four p-values)."""
    from cavityrom.compare import lines_verdict

    same = [_mode(bc, 1, i, f, "bending") for bc in PAPER_TABLE2_HZ
            for i, f in enumerate([18.0, 55.0, 150.0, 280.0])]
    v = lines_verdict(same, list(PAPER_TABLE2_HZ))
    assert len({s.p_value for s in v.scores}) == 1
    assert v.best_p_value == v.scores[0].p_value
    spread = {"free-free": [18.0, 55.0, 150.0], "fixed-free": [21.0, 47.0, 130.0, 290.0],
              "mid-fixed": [25.0, 62.0, 140.0], "fixed-fixed": [41.0, 120.0, 310.0]}
    modes = [_mode(bc, 0, i, f, "longitudinal") for bc, fs in spread.items() for i, f in enumerate(fs)]
    v = lines_verdict(modes, list(spread))
    best = min(v.scores, key=lambda s: s.score)
    assert best.support == v.best_support
    assert best.p_value <= v.best_p_value <= min(1.0, sum(s.p_value for s in v.scores))
    assert v.best_p_value > best.p_value  # picking the best of four costs something here
    assert f"p = {v.best_p_value:.2f} for the best of 4 supports" in v.text


def test_short_column_is_extended_by_elastic_modes_not_rigid_ones():
    """Oracle: counting. A free-free body whose elastic modes all lie above fmax (6 rigid modes
    below it): the 3 zeros take rigid modes and the 3 non-zero entries the next 3 elastic 3-D
    entries above fmax (one n = 1 pair, one n = 0 mode), so no entry stays unmatched. All
    three lie above every entry, so each permutation costs the same; the tie-break takes them
    in order (oracle: the order-preserving rule)."""
    modes = [_mode("free-free", 0, i, 0.0, "rigid") for i in (1, 2)]
    modes += [_mode("free-free", 1, i, 0.0, "rigid") for i in (1, 2)]
    modes += [_mode("free-free", 1, 3, 900.0, "bending"), _mode("free-free", 0, 3, 1200.0, "longitudinal"),
              _mode("free-free", 0, 4, 2000.0, "torsional")]
    rows = match_table2(modes, ["free-free"], fmax_hz=376.0)
    assert [r.family for r in rows[:3]] == ["rigid"] * 3
    assert [(r.computed_hz, r.family, r.copy) for r in rows[3:]] == [
        (900.0, "bending", 0), (900.0, "bending", 1), (1200.0, "longitudinal", 0)]
