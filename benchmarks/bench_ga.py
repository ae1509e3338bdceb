"""Benchmark: the genetic algorithm's cost evaluations and a sized-down campaign.

Usage:  .venv/bin/python benchmarks/bench_ga.py [--generations 3] [--population 12] [--workers 2]
                                               [--hours 10] [--seed 1] [--fmu] [--out DIR]
                                               [--compare 4] [--repeat 3] [--compare-only]
                                               [--baseline REF | --baseline-dir DIR]

Prints
* the evaluator against the pre-issue one (issue 15: "full GA ≤ 5 min, today 15 min", i.e. a 3×
  faster evaluation): the same candidates (gen 90 and ``--compare`` random genomes) through this
  code's evaluator and through commit 0dd69e9's (a child process, benchmarks/baseline.py),
  interleaved, best of ``--repeat`` per candidate; the ratio of the summed times (wall and CPU),
  the projected full-GA time (the issue's 15 min × the ratio; target ≤ 5 min, ratio ≤ 1/3) and
  whether every J is identical (``--compare 0`` skips this part). ``--baseline REF`` (default
  0dd69e9) is extracted with ``git archive`` into ``build/baseline-REF/``, ``--baseline-dir DIR``
  uses an existing checkout instead; the branch point (``git merge-base HEAD main``) runs the
  same way, to check that J did not change;
* the wall time of one 10-h candidate evaluation on the direct path (serial, in
  this process), for the gen-90 genome and a few random ones, and (``--fmu``)
  of the same gen-90 run through the FMUs, for reference;
* evaluations per second on ``--workers`` local worker processes;
* a sized-down ``tune`` (generations × population, 10-h candidates), its wall
  time, and the extrapolation to the thesis's 90 generations × 50 + 2 (the two
  elites are cached, so at most 50 + 89 × 50 = 4500 simulations);
* the speed-up over the thesis (≈ 55 s per candidate, about three days);
* the best J found beside the gen-90 design's J in the same scenario.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from baseline import Baseline, add_arguments, branch_point  # noqa: E402

from fmus.controller_fuzzy.thesis_data import THESIS_GENOMES  # noqa: E402
from orchestrator.campaigns import ga  # noqa: E402
from orchestrator.campaigns.executor import LocalExecutor  # noqa: E402
from orchestrator.cosim.scenario import load_scenario  # noqa: E402

THESIS_S_PER_CANDIDATE = 55.0
THESIS_GENERATIONS, THESIS_POPULATION, THESIS_ELITES = 90, 50, 2
ISSUE_TODAY_MIN, ISSUE_TARGET_MIN = 15.0, 5.0   # issue 15: full GA, 2 workers, with the pre-issue code


def compare_with_baseline(tree, genomes, hours, repeat, args) -> None:
    """This evaluator vs the pre-issue one and vs the branch point, same genomes, interleaved, best of ``repeat``."""
    bp = branch_point()
    keys = ("old", "bp", "new")
    wall = {k: [math.inf] * len(genomes) for k in keys}
    cpu = {k: [math.inf] * len(genomes) for k in keys}
    J = {k: [None] * len(genomes) for k in keys}
    with Baseline.from_args(args) as old, Baseline(commit=bp) as base:
        for b in (old, base):
            b.evaluate(genomes[0], hours)                     # imports and first-call costs, every side
        ga.evaluate_candidate({"tree": tree, "genome": genomes[0]})
        for i, g in enumerate(genomes):
            for _ in range(repeat):
                for k, b in (("old", old), ("bp", base)):
                    r = b.evaluate(g, hours)
                    wall[k][i], cpu[k][i] = min(wall[k][i], r["wall"]), min(cpu[k][i], r["cpu"])
                    J[k][i] = r["metrics"]["J"]
                t, c = time.perf_counter(), time.process_time()
                J["new"][i] = ga.evaluate_candidate({"tree": tree, "genome": g})["J"]
                wall["new"][i] = min(wall["new"][i], time.perf_counter() - t)
                cpu["new"][i] = min(cpu["new"][i], time.process_time() - c)
            print(f"  candidate {i} ({'gen 90' if i == 0 else 'random'}): wall pre-issue {wall['old'][i]:.3f} s, "
                  f"branch point {wall['bp'][i]:.3f} s, now {wall['new'][i]:.3f} s; J now {J['new'][i]:.12g}, "
                  f"branch point {J['bp'][i]:.12g}, pre-issue {J['old'][i]:.12g}")
    ratio = sum(wall["new"]) / sum(wall["old"])
    ratio_cpu = sum(cpu["new"]) / sum(cpu["old"])
    ratio_bp = sum(wall["new"]) / sum(wall["bp"])
    full = ISSUE_TODAY_MIN * ratio
    same_bp = J["new"] == J["bp"]
    same_old = sum(a == b for a, b in zip(J["new"], J["old"]))
    print(f"evaluator now / pre-issue ({old.label}), {len(genomes)} candidates, best of {repeat}: wall "
          f"{ratio:.2f}, CPU {ratio_cpu:.2f} (target <= {ISSUE_TARGET_MIN / ISSUE_TODAY_MIN:.2f}); "
          f"now / branch point ({bp}): wall {ratio_bp:.2f}")
    print(f"  projected full GA (90 x 52, 2 workers): {ISSUE_TODAY_MIN:g} min x {ratio:.2f} = {full:.1f} min "
          f"(target <= {ISSUE_TARGET_MIN:g} min: {'met' if full <= ISSUE_TARGET_MIN else 'NOT met'})")
    print(f"  J: {'identical to' if same_bp else 'DIFFERENT from'} the branch point for every candidate; "
          f"{same_old} of {len(genomes)} identical to the pre-issue code (main changed the genome decoding "
          f"since: nominal_q default, 3c2fb7d)")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--generations", type=int, default=3)
    ap.add_argument("--population", type=int, default=12)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--hours", type=float, default=10.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--fmu", action="store_true", help="also time the gen-90 run through the FMUs")
    ap.add_argument("--out", help="keep the tune's folder here (default: a temporary folder)")
    ap.add_argument("--compare", type=int, default=4, help="random genomes in the pre-issue comparison (0: skip it)")
    ap.add_argument("--repeat", type=int, default=3, help="pre-issue comparison: best of N per candidate")
    add_arguments(ap)
    ap.add_argument("--compare-only", action="store_true", help="only the pre-issue comparison")
    a = ap.parse_args(argv)

    scn = load_scenario(controller="fuzzy", hours=a.hours)
    tree = ga._base_tree(scn)
    rng = np.random.default_rng(a.seed)
    print(f"scenario: design case, {a.hours:g} h, gravity gradient only; model-code adapter (orchestrator.cosim.loop)")
    print(f"machine: {os.cpu_count()} cores, load average at start {os.getloadavg()[0]:.2f} "
          "(other jobs inflate the wall times; the CPU times below are less sensitive)")

    if a.compare:
        compare_with_baseline(tree, [THESIS_GENOMES[90], *ga.random_population(np.random.default_rng(a.seed + 1),
                                                                               a.compare)],
                              a.hours, a.repeat, a)
        if a.compare_only:
            return

    # 1. one candidate, serial
    ga._warm_up()
    t, c = time.perf_counter(), time.process_time()
    gen90 = ga.evaluate_candidate({"tree": tree, "genome": THESIS_GENOMES[90]})
    t_gen90, c_gen90 = time.perf_counter() - t, time.process_time() - c
    walls, cpus = [], []
    for g in ga.random_population(rng, 3):
        t, c = time.perf_counter(), time.process_time()
        ga.evaluate_candidate({"tree": tree, "genome": g})
        walls.append(time.perf_counter() - t)
        cpus.append(time.process_time() - c)
    cpu_per = float(np.mean([c_gen90, *cpus]))
    print(f"1 candidate, serial: gen-90 {t_gen90:.2f} s wall / {c_gen90:.2f} s CPU; random genomes "
          f"{', '.join(f'{w:.2f}' for w in walls)} s wall / {', '.join(f'{x:.2f}' for x in cpus)} s CPU")
    idle_full = (THESIS_POPULATION * THESIS_GENERATIONS) * cpu_per / a.workers
    print(f"  idle-machine estimate of the full design ({THESIS_POPULATION * THESIS_GENERATIONS} simulations, "
          f"{cpu_per:.2f} CPU s each, {a.workers} workers): {idle_full / 60:.1f} min "
          f"(an absolute time of this machine; the speed target is the --compare ratio); speed-up over the "
          f"thesis's 55 s/candidate: "
          f"{THESIS_S_PER_CANDIDATE / (cpu_per / a.workers):.0f}x")
    if a.fmu:
        from orchestrator.fmi_export.fmu_build import DEFAULT_OUT, build_all
        from orchestrator.cosim.loop import run_scenario

        build_all(DEFAULT_OUT, names=["dynamics", "fuzzy"], progress=lambda s: None)
        res = run_scenario(ga.candidate_scenario(scn, THESIS_GENOMES[90]), DEFAULT_OUT, progress=False)
        print(f"  same gen-90 run through the FMUs: {res.wall_s['total']:.2f} s, J = {res.metrics.J:.9g} "
              f"(direct: {gen90['J']:.9g})")

    # 2. throughput on the workers
    tasks = [{"tree": tree, "genome": g} for g in ga.random_population(rng, 4 * a.workers)]
    with LocalExecutor(a.workers, initializer=ga._warm_up) as ex:
        list(ex.map(ga.evaluate_candidate, tasks[: a.workers]))  # start the workers
        t = time.perf_counter()
        list(ex.map(ga.evaluate_candidate, tasks))
        wall = time.perf_counter() - t
    rate = len(tasks) / wall
    print(f"{len(tasks)} candidates on {a.workers} workers: {wall:.2f} s -> {rate:.3f} evaluations/s "
          f"({wall / len(tasks):.2f} s per candidate effective)")

    # 3. sized-down tune
    cfg = ga.GAConfig(generations=a.generations, population=a.population)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(a.out) if a.out else Path(tmp) / "tune"
        t = time.perf_counter()
        res = ga.tune(out, cfg, scn, seed=a.seed, workers=a.workers, best_run=False, log=lambda m: None,
                      progress=False)
        wall_tune = time.perf_counter() - t
    per_eval = wall_tune / max(res.evaluations, 1)
    full_evals = THESIS_POPULATION + (THESIS_GENERATIONS - 1) * THESIS_POPULATION
    full_wall = full_evals * per_eval
    thesis_wall = THESIS_GENERATIONS * (THESIS_POPULATION + THESIS_ELITES) * THESIS_S_PER_CANDIDATE
    print(f"tune {a.generations} generations x {a.population} (+{cfg.elites} elites), {a.workers} workers: "
          f"{wall_tune:.1f} s wall, {res.evaluations} simulations ({per_eval:.2f} s each, "
          f"{1 / per_eval:.3f}/s)")
    print(f"  extrapolated to {THESIS_GENERATIONS} x {THESIS_POPULATION}+{THESIS_ELITES} "
          f"(<= {full_evals} simulations): {full_wall / 60:.1f} min on this machine (the speed target is the "
          f"--compare ratio against the pre-issue evaluator, not an absolute time)")
    print(f"  speed-up over the thesis: {THESIS_S_PER_CANDIDATE / per_eval:.0f}x per candidate "
          f"({THESIS_S_PER_CANDIDATE:.0f} s vs {per_eval:.2f} s); whole design {thesis_wall / 3600:.0f} h "
          f"(thesis, ~3 days) vs {full_wall / 3600:.2f} h -> {thesis_wall / full_wall:.0f}x")
    print(f"  best J found: {res.best_J:.6g}; gen-90 design in the same scenario: {gen90['J']:.6g} "
          f"(ratio {res.best_J / gen90['J']:.3f})")
    bests = ", ".join(f"{h['best_J']:.5g}" for h in res.history)
    print(f"  history (best J): {bests}")


if __name__ == "__main__":
    main()
