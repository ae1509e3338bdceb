"""Mamdani FIS (fmus/controller_fuzzy/fis.py) against scikit-fuzzy and simpful.

* exact centroid vs an independent pipeline built from scikit-fuzzy primitives:
  ``skfuzzy.trimf`` fuzzification, plain min/max rule evaluation, an output
  universe made of the MF vertices, the clip points found by
  ``skfuzzy.interp_universe`` and the crossings of the clipped terms (found by
  sign changes on that universe), and ``skfuzzy.defuzz(..., 'centroid')``,
  which integrates the linear interpolant exactly;
* sampled centroid vs simpful's Mamdani engine with ``subdivisions = N``
  (simpful integrates on ``linspace(lo, hi, N)``, like MATLAB).

Semantic differences (docs/fuzzy.md) handled here:
* simpful's Triangular_MF treats a == b (or b == c) as a *shoulder* (μ = 1 on
  that side) and a == b == c as μ ≡ 1, while MATLAB / skfuzzy / ours give a
  right triangle / a singleton; the simpful comparison uses FIS without
  coincident vertices;
* simpful returns 0 when the aggregated set is empty, MATLAB and ours 0.5;
* skfuzzy's centroid integrates the linear interpolant, so a zero-width output
  MF (a spike) would get a spurious area; the skfuzzy comparison uses output
  half widths >= 1/63 and zero-width outputs are tested on their own.
"""
from __future__ import annotations

import itertools

import numpy as np
import pytest
import skfuzzy as fuzz
import simpful as sf

from fmus.controller_fuzzy.fis import MamdaniFIS, input_triangles, output_triangles, trimf
from fmus.controller_fuzzy.genome import THESIS_GENOMES, decode

MF = ("small", "med", "large")


def random_fis_params(rng, *, degenerate_inputs: bool):
    """Random FIS on the genome's 1/63 grid (degenerate inputs allowed or not)."""

    def inp():
        while True:
            r1 = int(rng.integers(0, 64))
            mid = sorted(int(v) for v in rng.integers(0, 64, size=3))
            l3 = int(rng.integers(0, 64))
            if degenerate_inputs or (r1 > 0 and l3 < 63 and mid[0] < mid[1] < mid[2]):
                return input_triangles(r1 / 63, [m / 63 for m in mid], l3 / 63)

    out = output_triangles(int(rng.integers(0, 64)) / 63, [int(h) / 63 for h in rng.integers(1, 32, size=3)])
    rules = [int(d) for d in rng.integers(0, 4, size=9)]
    return inp(), inp(), out, rules


def random_inputs(rng, n):
    """Mostly uniform on [0, 1], plus exact grid points (vertices), 0 and 1."""
    x = rng.uniform(0, 1, size=n)
    k = rng.random(n)
    x[k < 0.2] = rng.integers(0, 64, size=int((k < 0.2).sum())) / 63
    x[(k >= 0.2) & (k < 0.25)] = 0.0
    x[(k >= 0.25) & (k < 0.3)] = 1.0
    return x


def thesis_fis_params(gen: int, which: str):
    g = getattr(decode(THESIS_GENOMES[gen]), which)
    return g.input_q.triangles(), g.input_omega.triangles(), g.output.triangles(), list(g.rules)


# --------------------------------------------------------------------------
# Independent exact centroid from scikit-fuzzy primitives
# --------------------------------------------------------------------------
def skfuzzy_alpha(in1, in2, rules, x1, x2):
    mu1 = [fuzz.trimf(np.array([x1]), t)[0] for t in in1]
    mu2 = [fuzz.trimf(np.array([x2]), t)[0] for t in in2]
    alpha = [0.0, 0.0, 0.0]
    for i2, i1 in itertools.product(range(3), range(3)):
        d = rules[3 * i2 + i1]
        if d:
            alpha[d - 1] = max(alpha[d - 1], min(mu1[i1], mu2[i2]))
    return alpha


def skfuzzy_exact(in1, in2, out, rules, x1, x2, lo=-0.5, hi=1.5):
    alpha = skfuzzy_alpha(in1, in2, rules, x1, x2)
    if max(alpha) == 0:
        return 0.5
    u = {lo, hi}
    for t, a in zip(out, alpha):
        u.update(float(v) for v in t)
        if a > 0:
            u.update(float(v) for v in fuzz.interp_universe(np.asarray(t, float), np.array([0.0, 1.0, 0.0]), a))
    u0 = np.array(sorted(v for v in u if lo <= v <= hi))

    def terms(x):
        return np.array([np.fmin(a, fuzz.trimf(x, t)) for t, a in zip(out, alpha)])

    # Each clipped term is linear between consecutive points of u0: add crossings.
    ta, tb = terms(u0[:-1]), terms(u0[1:])
    extra = []
    for j, k in itertools.combinations(range(3), 2):
        d0 = ta[j] - ta[k]
        d1 = tb[j] - tb[k]
        for i in np.nonzero(d0 * d1 < 0)[0]:
            extra.append(u0[i] + d0[i] / (d0[i] - d1[i]) * (u0[i + 1] - u0[i]))
    universe = np.union1d(u0, extra)
    agg = terms(universe).max(axis=0)
    return float(fuzz.defuzz(universe, agg, "centroid"))


@pytest.mark.parametrize("seed", range(4))
def test_exact_centroid_matches_skfuzzy(seed):
    rng = np.random.default_rng(100 + seed)
    in1, in2, out, rules = random_fis_params(rng, degenerate_inputs=True)
    fis = MamdaniFIS(in1, in2, out, rules, defuzz="exact")
    x1 = random_inputs(rng, 300)
    x2 = random_inputs(rng, 300)
    ours = fis.evaluate(x1, x2)
    ref = np.array([skfuzzy_exact(in1, in2, out, rules, a, b) for a, b in zip(x1, x2)])
    np.testing.assert_allclose(ours, ref, rtol=0, atol=1e-9)


@pytest.mark.parametrize("which", ["p", "d"])
def test_exact_centroid_thesis_fis_matches_skfuzzy(which):
    rng = np.random.default_rng(7)
    in1, in2, out, rules = thesis_fis_params(90, which)
    fis = MamdaniFIS(in1, in2, out, rules, defuzz="exact")
    x1 = random_inputs(rng, 200)
    x2 = random_inputs(rng, 200)
    ref = np.array([skfuzzy_exact(in1, in2, out, rules, a, b) for a, b in zip(x1, x2)])
    np.testing.assert_allclose(fis.evaluate(x1, x2), ref, rtol=0, atol=1e-9)


def test_firing_matches_skfuzzy_including_degenerate_mfs():
    rng = np.random.default_rng(3)
    for _ in range(5):
        in1, in2, out, rules = random_fis_params(rng, degenerate_inputs=True)
        fis = MamdaniFIS(in1, in2, out, rules)
        x1, x2 = random_inputs(rng, 200), random_inputs(rng, 200)
        ref = np.array([skfuzzy_alpha(in1, in2, rules, a, b) for a, b in zip(x1, x2)])
        np.testing.assert_array_equal(fis.firing(x1, x2), ref)


def test_trimf_matches_skfuzzy_semantics():
    x = np.concatenate([np.linspace(-1, 2, 301), np.arange(64) / 63])
    for tri in ([0.2, 0.4, 0.9], [0.0, 0.0, 0.0], [0.3, 0.3, 0.5], [0.3, 0.5, 0.5], [-0.2, 0.0, 0.2], [1, 1, 1]):
        np.testing.assert_array_equal(trimf(x, np.array([tri]))[:, 0], fuzz.trimf(x, tri))


# --------------------------------------------------------------------------
# Sampled centroid vs simpful
# --------------------------------------------------------------------------
def simpful_system(in1, in2, out, rules, n_points):
    fs = sf.FuzzySystem(show_banner=False)
    for name, tri, uod in (("q", in1, [0, 1]), ("w", in2, [0, 1]), ("y", out, [-0.5, 1.5])):
        sets = [sf.TriangleFuzzySet(float(a), float(b), float(c), term=m) for (a, b, c), m in zip(tri, MF)]
        fs.add_linguistic_variable(name, sf.LinguisticVariable(sets, universe_of_discourse=uod))
    text = []
    for i2, i1 in itertools.product(range(3), range(3)):
        d = rules[3 * i2 + i1]
        if d:
            text.append(f"IF (q IS {MF[i1]}) AND (w IS {MF[i2]}) THEN (y IS {MF[d - 1]})")
    fs.add_rules(text)

    def run(x1, x2):
        fs.set_variable("q", float(x1))
        fs.set_variable("w", float(x2))
        return fs.Mamdani_inference(["y"], subdivisions=n_points, ignore_warnings=True)["y"]

    return run


@pytest.mark.parametrize("case", ["rand0", "rand1", "rand2", "gen90p", "gen90d"])
def test_sampled_centroid_matches_simpful(case):
    rng = np.random.default_rng({"rand0": 1, "rand1": 2, "rand2": 3, "gen90p": 4, "gen90d": 5}[case])
    if case.startswith("gen90"):
        in1, in2, out, rules = thesis_fis_params(90, case[-1])
    else:
        in1, in2, out, rules = random_fis_params(rng, degenerate_inputs=False)
        rules[0] = rules[0] or 1  # make sure something fires at (0, 0)
    n_points = {"rand0": 181, "rand1": 101, "rand2": 181, "gen90p": 181, "gen90d": 181}[case]
    fis = MamdaniFIS(in1, in2, out, rules, defuzz="sampled", n_points=n_points)
    run = simpful_system(in1, in2, out, rules, n_points)
    n = 220
    x1, x2 = random_inputs(rng, n), random_inputs(rng, n)
    ours = fis.evaluate(x1, x2)
    ref = np.array([run(a, b) for a, b in zip(x1, x2)])
    empty = fis.firing(x1, x2).max(axis=1) == 0
    # No mass: MATLAB and ours give the middle of the range, simpful gives 0.
    assert np.all(ours[empty] == 0.5)
    assert np.all(ref[empty] == 0.0)
    np.testing.assert_allclose(ours[~empty], ref[~empty], rtol=0, atol=1e-9)
    assert (~empty).sum() > n // 3


# --------------------------------------------------------------------------
# Own properties
# --------------------------------------------------------------------------
def test_sampled_converges_to_exact():
    rng = np.random.default_rng(11)
    in1, in2, out, rules = random_fis_params(rng, degenerate_inputs=True)
    x1, x2 = random_inputs(rng, 50), random_inputs(rng, 50)
    exact = MamdaniFIS(in1, in2, out, rules, defuzz="exact").evaluate(x1, x2)
    fine = MamdaniFIS(in1, in2, out, rules, defuzz="sampled", n_points=200_001).evaluate(x1, x2)
    np.testing.assert_allclose(fine, exact, atol=1e-7)


def test_single_rule_gives_mf_centroid():
    out = output_triangles(0.3, [10 / 63, 20 / 63, 5 / 63])
    ins = input_triangles(0.5, [0.2, 0.5, 0.8], 0.5)
    for j in range(3):
        rules = [0] * 9
        rules[4] = j + 1  # (med, med)
        fis = MamdaniFIS(ins, ins, out, rules, defuzz="exact")
        assert fis.evaluate(0.5, 0.5) == pytest.approx(out[j][1], abs=1e-12)
        # any clip level of a single isosceles triangle keeps the centroid at its centre
        assert fis.evaluate(0.4, 0.45) == pytest.approx(out[j][1], abs=1e-12)


def test_no_fire_gives_middle_of_range():
    ins = input_triangles(0.1, [0.4, 0.5, 0.6], 0.9)
    out = output_triangles(0.5, [0.3, 0.3, 0.3])
    for method in ("sampled", "exact"):
        fis = MamdaniFIS(ins, ins, out, [1, 0, 0, 0, 0, 0, 0, 0, 3], defuzz=method)
        np.testing.assert_array_equal(fis.evaluate(np.array([0.3, 0.5, 0.05]), np.array([0.3, 0.5, 0.5])), 0.5)
        assert fis.evaluate(0.0, 0.0) == pytest.approx(0.0, abs=1e-12)
        assert fis.evaluate(1.0, 1.0) == pytest.approx(1.0, abs=1e-12)


def test_zero_width_output_mf():
    ins = input_triangles(0.5, [0.2, 0.5, 0.8], 0.5)
    # MF2 centre 0.5 is a sample point of linspace(-0.5, 1.5, 181) (index 90);
    # 10/63 is not.
    for centre, on_grid in ((0.5, True), (10 / 63, False)):
        out = output_triangles(centre, [0.2, 0.0, 0.2])
        rules = [0] * 9
        rules[4] = 2
        s = MamdaniFIS(ins, ins, out, rules, defuzz="sampled")
        e = MamdaniFIS(ins, ins, out, rules, defuzz="exact")
        # exact: zero area -> no mass -> 0.5; sampled: point mass if on the grid
        assert e.evaluate(0.5, 0.5) == 0.5
        assert s.evaluate(0.5, 0.5) == pytest.approx(centre if on_grid else 0.5, abs=1e-12)
        # with another fired MF the spike does not move the exact centroid
        rules2 = list(rules)
        rules2[3] = 3  # k = 3: rate med (i2 = 1), attitude small (i1 = 0) -> large
        e2 = MamdaniFIS(ins, ins, out, rules2, defuzz="exact")
        only_large = MamdaniFIS(ins, ins, out, [0, 0, 0, 3, 0, 0, 0, 0, 0], defuzz="exact")
        assert e2.evaluate(0.25, 0.5) == pytest.approx(only_large.evaluate(0.25, 0.5), abs=1e-12)


def test_shapes_and_scalars():
    p = thesis_fis_params(90, "p")
    fis = MamdaniFIS(*p)
    assert isinstance(fis.evaluate(0.1, 0.2), float)
    assert fis.evaluate(np.zeros((4, 5)), 0.3).shape == (4, 5)
    v = fis.evaluate(np.array([0.1, 0.7]), np.array([0.2, 0.9]))
    assert v[0] == fis.evaluate(0.1, 0.2) and v[1] == fis.evaluate(0.7, 0.9)


def test_rule_index_convention():
    """k = 3·i_rate + i_attitude: a rule on (rate small, attitude large) is digit 2."""
    ins = input_triangles(0.2, [0.3, 0.5, 0.7], 0.8)
    out = output_triangles(0.5, [0.2, 0.2, 0.2])
    rules = [0, 0, 3, 0, 0, 0, 0, 0, 0]
    fis = MamdaniFIS(ins, ins, out, rules, defuzz="exact")
    assert fis.evaluate(1.0, 0.0) == pytest.approx(1.0, abs=1e-12)   # attitude large, rate small: fires
    assert fis.evaluate(0.0, 1.0) == 0.5                              # transposed: nothing fires


@pytest.mark.parametrize(
    "kwargs, msg",
    [
        ({"rules": [0] * 8}, "rules"),
        ({"rules": [4] + [0] * 8}, "rules"),
        ({"defuzz": "bisector"}, "defuzz"),
        ({"n_points": 1}, "n_points"),
        ({"output_mfs": [[0, 1, 0.5]] * 3}, "output_mfs"),
    ],
)
def test_bad_parameters(kwargs, msg):
    ins = input_triangles(0.2, [0.3, 0.5, 0.7], 0.8)
    base = dict(input1_mfs=ins, input2_mfs=ins, output_mfs=output_triangles(0.5, [0.2] * 3), rules=[1] * 9)
    base.update(kwargs)
    with pytest.raises(ValueError, match=msg):
        MamdaniFIS(**base)
