"""Benchmark: our plant vs Basilisk on the uncontrolled gravity-gradient case (10 h, RK4, 10-s step).

Usage:  .venv/bin/python benchmarks/bench_basilisk.py
Needs the benchmark-only dependency ``bsk`` (PyPI; not a project dependency:
it pins older sgp4/tqdm/pillow than the project does, so install it with
``pip install bsk`` and then re-pin the project's versions, or use a separate venv).

Scenario: hub with the design inertia, the PlantParameters defaults' initial
attitude and rate, no control, gravity gradient on. Basilisk: point-mass Earth
(its μ), the orbit of our SGP4 state at t = 0 as osculating initial condition
(so the orbits agree to the J2/drag drift), GravityGradientEffector,
svIntegratorRK4 at a fixed 10-s step. Ours: CubeSatPlant (SGP4 + IGRF, GG
only) at 10-s communication steps, do_step + outputs() per step.

Each code's accuracy is its 10-h attitude difference from a converged run of
the same code (Basilisk: 0.25-s step; ours: max_step_s and max_angle_rad / 16);
both must be within 1e-5°. The time ratio ours/Basilisk is measured in the same
command (best of REPEATS each).
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fmus.common import quaternion  # noqa: E402
from fmus.dynamics.plant import CubeSatPlant, PlantParameters  # noqa: E402

DURATION_S = 36000.0
STEP_S = 10.0
REPEATS = 3
TOL_DEG = 1e-5


def angle_deg(q1, q2) -> float:
    qe = quaternion.error_quaternion(q1, q2)
    return float(np.degrees(2.0 * np.arcsin(min(1.0, np.linalg.norm(qe[1:])))))


def run_ours(dt_s: float = STEP_S, **kw):
    t0 = time.perf_counter()
    plant = CubeSatPlant(PlantParameters(**kw))
    zero = (0.0, 0.0, 0.0)
    for _ in range(int(round(DURATION_S / dt_s))):
        plant.do_step(dt_s, zero)
        plant.outputs()
    return time.perf_counter() - t0, plant.q_BN


def run_basilisk(step_s: float, gravity_gradient: bool = True):
    from Basilisk.simulation import GravityGradientEffector, spacecraft, svIntegrators
    from Basilisk.utilities import RigidBodyKinematics as rbk
    from Basilisk.utilities import SimulationBaseClass, macros, simIncludeGravBody

    p = PlantParameters()
    r0, v0 = CubeSatPlant(p).orbit.state(0.0)
    t0 = time.perf_counter()
    sim = SimulationBaseClass.SimBaseClass()
    proc = sim.CreateNewProcess("dyn")
    proc.addTask(sim.CreateNewTask("dynTask", macros.sec2nano(step_s)))
    sc = spacecraft.Spacecraft()
    sc.ModelTag = "cubesat"
    sc.hub.mHub = 1.0
    sc.hub.IHubPntBc_B = np.diag(p.inertia_B_kgm2).tolist()
    q0 = np.array(p.q0_BN)
    q0 = q0 if q0[0] >= 0 else -q0
    sc.hub.sigma_BNInit = [[c] for c in rbk.EP2MRP(q0)]
    sc.hub.omega_BN_BInit = [[c] for c in p.omega0_BN_B_radps]
    sc.hub.r_CN_NInit = [[c] for c in r0[0]]
    sc.hub.v_CN_NInit = [[c] for c in v0[0]]
    integ = svIntegrators.svIntegratorRK4(sc)
    sc.setIntegrator(integ)
    grav = simIncludeGravBody.gravBodyFactory()
    earth = grav.createEarth()
    earth.isCentralBody = True
    grav.addBodiesTo(sc)
    gg = GravityGradientEffector.GravityGradientEffector()
    gg.ModelTag = "gg"
    gg.addPlanetName(earth.planetName)
    sim.AddModelToTask("dynTask", sc)
    if gravity_gradient:
        sc.addDynamicEffector(gg)
        sim.AddModelToTask("dynTask", gg)
    sim.InitializeSimulation()
    sim.ConfigureStopTime(macros.sec2nano(DURATION_S))
    sim.ExecuteSimulation()
    wall = time.perf_counter() - t0
    sigma = np.array(sc.scStateOutMsg.read().sigma_BN)
    return wall, np.array(rbk.MRP2EP(sigma))


def main() -> None:
    try:
        import Basilisk  # noqa: F401  (availability check)
    except ImportError:
        print("Basilisk (PyPI bsk) is not installed: pip install bsk  — benchmark skipped")
        return
    print(f"uncontrolled GG case, 10 h, fixed {STEP_S:g}-s steps, best of {REPEATS}")
    t_b = min(run_basilisk(STEP_S)[0] for _ in range(REPEATS))
    _, q_b = run_basilisk(STEP_S)
    _, q_b_ref = run_basilisk(0.25)
    t_o = min(run_ours()[0] for _ in range(REPEATS))
    _, q_o = run_ours()
    d = PlantParameters()
    _, q_o_ref = run_ours(max_step_s=d.max_step_s / 16, max_angle_rad=d.max_angle_rad / 16)
    e_b, e_o = angle_deg(q_b, q_b_ref), angle_deg(q_o, q_o_ref)
    print(f"  Basilisk RK4 10 s : wall {t_b:7.3f} s   error vs its 0.25-s run  {e_b:.2e}°  "
          f"{'OK' if e_b < TOL_DEG else 'FAIL'} (< {TOL_DEG:g}°)")
    print(f"  ours (defaults)   : wall {t_o:7.3f} s   error vs its /16 run     {e_o:.2e}°  "
          f"{'OK' if e_o < TOL_DEG else 'FAIL'} (< {TOL_DEG:g}°)")
    print(f"  ratio ours/Basilisk wall time: {t_o / t_b:.2f}")
    print(f"  (cross-code attitude difference after 10 h: {angle_deg(q_o, q_b):.3g}° — different orbit "
          f"models: SGP4 vs Kepler, and our plant also evaluates IGRF at every node)")
    _, q_b_free = run_basilisk(STEP_S, gravity_gradient=False)
    _, q_o_free = run_ours(gravity_gradient=False)
    print(f"  convention check, torque-free: ours vs Basilisk after 10 h {angle_deg(q_o_free, q_b_free):.2e}°")


if __name__ == "__main__":
    main()
