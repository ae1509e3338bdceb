"""Benchmark: 10 h uncontrolled run of the default (design-case) plant.

Usage:  .venv/bin/python benchmarks/bench_plant_model.py
Prints wall time, µs per do_step and tracemalloc peak for 1 s and 10 s
communication steps (gravity gradient on, aero/solar off, zero dipole).
"""
from __future__ import annotations

import sys
import time
import tracemalloc
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fmus.dynamics.plant import CubeSatPlant, PlantParameters  # noqa: E402

DURATION_S = 36000.0


def run(dt_s: float, trace_memory: bool, **overrides) -> tuple[float, float, int]:
    params = PlantParameters(**overrides)
    if trace_memory:
        tracemalloc.start()
    t0 = time.perf_counter()
    plant = CubeSatPlant(params)
    n = int(round(DURATION_S / dt_s))
    zero = (0.0, 0.0, 0.0)
    for _ in range(n):
        plant.do_step(dt_s, zero)
        plant.outputs()
    wall = time.perf_counter() - t0
    peak = 0
    if trace_memory:
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    return wall, wall / n * 1e6, peak


def main() -> None:
    print(f"10 h uncontrolled design case, max_step_s={PlantParameters().max_step_s} s, "
          f"do_step + outputs() per communication step")
    for dt in (1.0, 10.0):
        wall, us, _ = run(dt, trace_memory=False)
        _, _, peak = run(dt, trace_memory=True)
        print(f"  dt={dt:5.1f} s: steps={int(DURATION_S / dt):6d}  wall={wall:7.2f} s  "
              f"{us:8.1f} µs/step  peak traced memory={peak / 1024:8.1f} KiB (separate traced run)")
    wall, us, _ = run(10.0, trace_memory=False, aero=True, solar=True)
    print(f"  dt= 10.0 s, GG+aero+SRP: wall={wall:7.2f} s  {us:8.1f} µs/step")


if __name__ == "__main__":
    main()
