"""Speed of the vectorised Mamdani FIS against scikit-fuzzy's ControlSystemSimulation.

Same FIS (the gen-90 P or D FIS of the thesis, decoded from its genome) in
both; time per evaluation. Usage::

    .venv/bin/python benchmarks/bench_fuzzy_inference.py [--fis p|d] [--n-skfuzzy 300] [--n-ours 20000]

Prints the per-evaluation times, the speed ratios and the agreement between
the two (skfuzzy's centroid integrates the aggregated set sampled on its
universe plus the clip points, so it is close to our exact centroid but misses
the kinks where two clipped terms cross; see docs/fuzzy.md).
"""
from __future__ import annotations

import argparse
import itertools
import os
import sys
import time
import warnings

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from fmus.controller_fuzzy.fis import MF_NAMES, MamdaniFIS  # noqa: E402
from fmus.controller_fuzzy.genome import THESIS_GENOMES, decode  # noqa: E402


def skfuzzy_simulation(in1, in2, out, rules, out_universe):
    import skfuzzy as fuzz
    from skfuzzy import control as ctrl

    # Input universes on the genome's 1/63 grid (covers every vertex, [-1, 2]),
    # so skfuzzy's interpolated fuzzification is exact for these triangles.
    u_in = np.linspace(-1.0, 2.0, 3 * 63 + 1)
    q = ctrl.Antecedent(u_in, "q")
    w = ctrl.Antecedent(u_in, "w")
    y = ctrl.Consequent(out_universe, "y", defuzzify_method="centroid")
    for var, tri in ((q, in1), (w, in2), (y, out)):
        for name, abc in zip(MF_NAMES, tri):
            var[name] = fuzz.trimf(var.universe, abc)
    rule_objs = []
    for i2, i1 in itertools.product(range(3), range(3)):
        d = rules[3 * i2 + i1]
        if d:
            rule_objs.append(ctrl.Rule(q[MF_NAMES[i1]] & w[MF_NAMES[i2]], y[MF_NAMES[d - 1]]))
    sim = ctrl.ControlSystemSimulation(ctrl.ControlSystem(rule_objs))

    def run(x1, x2):
        sim.input["q"] = x1
        sim.input["w"] = x2
        sim.compute()
        return sim.output["y"]

    return run


def best_time(fn, repeat):
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fis", choices=("p", "d"), default="p")
    ap.add_argument("--n-skfuzzy", type=int, default=300)
    ap.add_argument("--n-ours", type=int, default=20000)
    args = ap.parse_args(argv)

    g = getattr(decode(THESIS_GENOMES[90]), args.fis)
    tri = (g.input_q.triangles(), g.input_omega.triangles(), g.output.triangles(), list(g.rules))
    ours_s = MamdaniFIS(*tri, defuzz="sampled", n_points=181)
    ours_e = MamdaniFIS(*tri, defuzz="exact")

    rng = np.random.default_rng(0)
    x1 = rng.uniform(0, 1, 4 * args.n_ours)
    x2 = rng.uniform(0, 1, 4 * args.n_ours)
    fired = ours_s.firing(x1, x2).max(axis=1) > 0  # skfuzzy raises when nothing fires
    x1, x2 = x1[fired][: args.n_ours], x2[fired][: args.n_ours]
    n_sk = args.n_skfuzzy

    grid181 = np.linspace(-0.5, 1.5, 181)
    # 181 points miss the output MF vertices (multiples of 1/63): a second
    # universe adds them, so that skfuzzy represents the triangles exactly.
    grid_v = np.union1d(grid181, np.unique(np.clip(np.asarray(tri[2]).ravel(), -0.5, 1.5)))
    res = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for key, uni in (("181", grid181), ("181+vertices", grid_v)):
            sk = skfuzzy_simulation(*tri, uni)
            sk(x1[0], x2[0])
            t0 = time.perf_counter()
            y = np.array([sk(a, b) for a, b in zip(x1[:n_sk], x2[:n_sk])])
            res[key] = ((time.perf_counter() - t0) / n_sk, y)
    t_sk = res["181"][0]

    n = x1.size
    t_vs = best_time(lambda: ours_s.evaluate(x1, x2), 5) / n
    t_ve = best_time(lambda: ours_e.evaluate(x1, x2), 5) / n
    m = 300
    t_1s = best_time(lambda: [ours_s.evaluate(float(a), float(b)) for a, b in zip(x1[:m], x2[:m])], 3) / m
    t_1e = best_time(lambda: [ours_e.evaluate(float(a), float(b)) for a, b in zip(x1[:m], x2[:m])], 3) / m

    y_e = ours_e.evaluate(x1[:n_sk], x2[:n_sk])
    y_s = ours_s.evaluate(x1[:n_sk], x2[:n_sk])

    print(f"gen-90 {args.fis.upper()} FIS, {n} vectorised evaluations, {n_sk} skfuzzy evaluations")
    for key, (t, _) in res.items():
        print(f"  skfuzzy ControlSystemSimulation, output universe {key:>12}: {t * 1e6:9.1f} us / evaluation")
    print(f"  ours, vectorised, sampled (181) : {t_vs * 1e6:10.3f} us / evaluation   ratio {t_sk / t_vs:8.0f}x")
    print(f"  ours, vectorised, exact         : {t_ve * 1e6:10.3f} us / evaluation   ratio {t_sk / t_ve:8.0f}x")
    print(f"  ours, scalar call, sampled      : {t_1s * 1e6:10.1f} us / evaluation   ratio {t_sk / t_1s:8.1f}x")
    print(f"  ours, scalar call, exact        : {t_1e * 1e6:10.1f} us / evaluation   ratio {t_sk / t_1e:8.1f}x")
    print("  (ratios against skfuzzy with the 181-point universe)")
    for key, (_, y) in res.items():
        print(f"  max |ours exact - skfuzzy[{key}]| = {np.abs(y_e - y).max():.2e}   "
              f"max |ours sampled - skfuzzy[{key}]| = {np.abs(y_s - y).max():.2e}")
    ratio = t_sk / t_vs
    print(f"speed ratio (vectorised sampled vs skfuzzy): {ratio:.0f}x  (target >= 50x: {'met' if ratio >= 50 else 'NOT met'})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
