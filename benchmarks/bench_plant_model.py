"""Benchmark: 10 h uncontrolled run of the default (design-case) plant.

Usage:  .venv/bin/python benchmarks/bench_plant_model.py
Prints wall time, µs per do_step (+ outputs()) and tracemalloc peak for 1 s and
10 s communication steps (gravity gradient on, aero/solar off, zero dipole),
for the current plant and — when git can show it — the fixed-1-s-RK4 plant of
commit OLD_COMMIT, loaded from git into a throw-away module, with the ratio
new/old measured in the same command. Also the 10-h attitude difference
between the two (both converged to ≪ 0.01°).

Then the environment grid (default env_step_s) against exact node evaluation
(env_step_s = 0, the look-ahead batching of the previous plant) in the same
command, for the 10-s grid and for the fuzzy duty cycle's step pattern (10-s
grid + switching instants of a 26 s on / 45 s off cycle, dt changing at almost
every step), with the process-wide grid cache cold (cleared before the run) and
warm (a second plant on the same orbit, as for GA candidates).
"""
from __future__ import annotations

import importlib.util
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fmus.common import quaternion  # noqa: E402
from fmus.dynamics import plant as plant_new  # noqa: E402

DURATION_S = 36000.0
#: The last commit with the fixed-step (max_step_s = 1 s, NumPy-stage) plant.
OLD_COMMIT = "3789a75"


def load_old_plant():
    """fmus/dynamics/plant.py of OLD_COMMIT as module fmus.dynamics._plant_old, or None."""
    try:
        src = subprocess.run(["git", "-C", str(ROOT), "show", f"{OLD_COMMIT}:fmus/dynamics/plant.py"],
                             check=True, capture_output=True, text=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return None
    spec = importlib.util.spec_from_loader("fmus.dynamics._plant_old", loader=None)
    mod = importlib.util.module_from_spec(spec)
    mod.__package__ = "fmus.dynamics"
    sys.modules[spec.name] = mod                     # dataclasses looks the module up
    exec(compile(src, f"{OLD_COMMIT}:fmus/dynamics/plant.py", "exec"), mod.__dict__)
    return mod


def run(mod, dt_s: float, trace_memory: bool, **overrides):
    params = mod.PlantParameters(**overrides)
    if trace_memory:
        tracemalloc.start()
    t0 = time.perf_counter()
    plant = mod.CubeSatPlant(params)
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
    return wall, wall / n * 1e6, peak, plant.q_BN


def fuzzy_pattern_steps(t_on_s: float = 26.0, t_off_s: float = 45.0, grid_s: float = 10.0) -> list:
    """Communication steps of the fuzzy closed loop: the 10-s grid merged with the switching instants."""
    period = t_on_s + t_off_s
    k = np.arange(int(DURATION_S // period) + 1) * period
    t = np.unique(np.concatenate([np.arange(0.0, DURATION_S + 1e-9, grid_s), k, k + t_on_s]))
    t = t[t <= DURATION_S]
    return np.diff(t).tolist()


def run_steps(steps, cold: bool, **overrides):
    """Wall time of a plant run over the given steps (zero dipole), environment cache cold or warm."""
    if cold:
        plant_new.clear_environment_cache()
    t0 = time.perf_counter()
    plant = plant_new.CubeSatPlant(plant_new.PlantParameters(**overrides))
    zero = (0.0, 0.0, 0.0)
    for dt in steps:
        plant.do_step(dt, zero)
        plant.outputs()
    return time.perf_counter() - t0, plant.q_BN


def environment_grid_table(repeat: int = 3) -> None:
    d = plant_new.PlantParameters()
    print(f"environment grid (env_step_s={d.env_step_s} s) vs exact nodes (env_step_s=0), 10 h, best of {repeat}:")
    for label, steps in (("10-s grid", [10.0] * int(DURATION_S / 10.0)),
                         ("fuzzy pattern", fuzzy_pattern_steps())):
        exact = min(run_steps(steps, False, env_step_s=0.0)[0] for _ in range(repeat))
        cold = min(run_steps(steps, True)[0] for _ in range(repeat))
        warm = min(run_steps(steps, False)[0] for _ in range(repeat))
        q_e = run_steps(steps, False, env_step_s=0.0)[1]
        q_g = run_steps(steps, False)[1]
        print(f"  {label:13s} steps={len(steps):5d}  exact {exact:6.3f} s   grid cold {cold:6.3f} s "
              f"(×{exact / cold:4.1f})   grid warm {warm:6.3f} s (×{exact / warm:4.1f})   "
              f"attitude grid vs exact {angle_deg(q_g, q_e):.1e}°")


def angle_deg(q1, q2) -> float:
    qe = quaternion.error_quaternion(q1, q2)
    return float(np.degrees(2.0 * np.arcsin(min(1.0, np.linalg.norm(qe[1:])))))


def main() -> None:
    old = load_old_plant()
    p = plant_new.PlantParameters()
    print(f"10 h uncontrolled design case, do_step + outputs() per communication step; new plant: "
          f"max_step_s={p.max_step_s} s, max_angle_rad={p.max_angle_rad}")
    if old is None:
        print(f"  (old plant of {OLD_COMMIT} not available from git: no ratios)")
    for dt in (1.0, 10.0):
        wall, us, _, q_new = run(plant_new, dt, trace_memory=False)
        _, _, peak, _ = run(plant_new, dt, trace_memory=True)
        print(f"  new dt={dt:5.1f} s: steps={int(DURATION_S / dt):6d}  wall={wall:7.3f} s  {us:8.1f} µs/step  "
              f"peak traced memory={peak / 1024:8.1f} KiB (separate traced run)")
        if old is not None:
            wall_o, us_o, _, q_old = run(old, dt, trace_memory=False)
            _, _, peak_o, _ = run(old, dt, trace_memory=True)
            print(f"  old dt={dt:5.1f} s: steps={int(DURATION_S / dt):6d}  wall={wall_o:7.3f} s  {us_o:8.1f} µs/step  "
                  f"peak traced memory={peak_o / 1024:8.1f} KiB")
            print(f"      ratio new/old: wall {wall / wall_o:.3f} (×{wall_o / wall:.1f} faster), "
                  f"peak memory {peak / max(peak_o, 1):.2f}; attitude new vs old after 10 h "
                  f"{angle_deg(q_new, q_old):.2e}°")
    wall, us, _, _ = run(plant_new, 10.0, trace_memory=False, aero=True, solar=True)
    line = f"  new dt= 10.0 s, GG+aero+SRP: wall={wall:7.3f} s  {us:8.1f} µs/step"
    if old is not None:
        wall_o, _, _, _ = run(old, 10.0, trace_memory=False, aero=True, solar=True)
        line += f"   (old {wall_o:.3f} s, ratio new/old {wall / wall_o:.3f})"
    print(line)
    environment_grid_table()


if __name__ == "__main__":
    main()
