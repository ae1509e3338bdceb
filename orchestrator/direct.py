"""The same closed loop as the FMU master, on the model code directly (no FMI).

It runs the plant and controller model code that the FMUs wrap, with the same
parameters, the same communication points and the same coupling order as
``master.run_closed_loop``, and computes the metrics with the same module. It is
the fast path of the design tools (genetic algorithm, Monte Carlo); the test
``tests/test_direct.py`` shows that it gives the FMU master's metrics (to 1e-9
relative, in practice bit-identical), which is what makes it legitimate.
"""
from __future__ import annotations

import numpy as np

from fmus.control.sampled_controller import ControllerSettings, SampledController
from fmus.controller_fuzzy.law import FuzzyLaw, design_from
from fmus.controller_lqr.law import LQRLaw
from fmus.controller_pd.law import PDLaw
from fmus.dynamics.plant import CubeSatPlant, PlantParameters

from .master import controller_parameters, next_communication_point, plant_parameters
from .metrics import Metrics, compute_metrics


def _vec(p, prefix, comps="xyz"):
    return tuple(float(p[f"{prefix}_{c}"]) for c in comps)


def plant_from_parameters(p: dict) -> CubeSatPlant:
    """The CubeSatPlant the dynamics FMU builds from the same FMU parameter values."""
    d = PlantParameters()
    return CubeSatPlant(PlantParameters(
        inertia_B_kgm2=_vec(p, "inertia_B"), q0_BN=_vec(p, "q0_BN", "wxyz"),
        omega0_BN_B_radps=_vec(p, "omega0_BN_B"), tle_line1=p["tle_line1"], tle_line2=p["tle_line2"],
        start_epoch=p["start_epoch"], gravity_gradient=bool(p["gravity_gradient"]), aero=bool(p["aero"]),
        solar=bool(p["solar"]), rho_kgpm3=float(p["rho_kgpm3"]), drag_coefficient=float(p["drag_coefficient"]),
        face_area_B_m2=_vec(p, "face_area_B"), cp_offset_B_m=_vec(p, "cp_offset_B"),
        m_max_Am2=float(p["m_max_Am2"]), max_step_s=float(p.get("max_step_s", d.max_step_s)),
        max_angle_rad=float(p.get("max_angle_rad", d.max_angle_rad)),
        env_step_s=float(p.get("env_step_s", d.env_step_s))))


def controller_from_parameters(name: str, p: dict) -> SampledController:
    """The SampledController a controller FMU builds from the same FMU parameter values."""
    if name == "fuzzy":
        design = design_from(p["genome"], p.get("design_json", ""))
        t_on, t_off = float(design.t_on_s), float(design.t_off_s)
        law = FuzzyLaw(design, _vec(p, "inertia"), p["centroid"], int(p["centroid_points"]))
    else:
        t_on, t_off = float(p["t_on_s"]), float(p["t_off_s"])
        if name == "pd":
            law = PDLaw(float(p["P"]), float(p["D"]), _vec(p, "inertia"))
        else:
            K = np.array([[float(p[f"K_{i + 1}{j + 1}"]) for j in range(6)] for i in range(3)])
            law = LQRLaw(K, p["mapping"])
    settings = ControllerSettings(q_desired=_vec(p, "q_d", "wxyz"), t_on_s=t_on, t_off_s=t_off,
                                  m_max_Am2=float(p["m_max_Am2"]), saturation=p["saturation"],
                                  error_sign=p["error_sign"])
    return SampledController(law, settings)


def run_direct(scn, plant_scn=None) -> tuple[Metrics, dict]:
    """Closed loop of a scenario on the model code; returns (metrics, samples).

    samples: {"t_s": (N,), "q_BN": (N, 4), "omega_BN_B": (N, 3)} at the
    communication points of the FMU master. ``plant_scn``: build the plant from
    another scenario than the controller (e.g. an uncertain inertia that the
    controller does not know); default the same.
    """
    t_end = float(scn["run.hours"]) * 3600.0
    dt_out = float(scn["run.output_step_s"])
    plant = plant_from_parameters(plant_parameters(plant_scn if plant_scn is not None else scn))
    ctrl = controller_from_parameters(scn.controller, controller_parameters(scn))
    ts, qs, ws = [], [], []
    t = 0.0
    k_grid = 0
    tol = 1e-9 * max(1.0, t_end)
    while True:
        q = plant.q_BN
        w = plant.omega_BN_B
        b = plant.outputs()["b_B_T"]
        ctrl.sample(t, q, w, b)
        out = ctrl.outputs()
        ts.append(t)
        qs.append(q)
        ws.append(w)
        if t >= t_end - tol:
            break
        t_next, k_grid = next_communication_point(t, k_grid, dt_out, out["t_next_switch_s"], t_end, tol)
        plant.do_step(t_next - t, out["m_cmd_B"])
        t = t_next
    samples = {"t_s": np.array(ts), "q_BN": np.array(qs), "omega_BN_B": np.array(ws)}
    m = compute_metrics(samples["t_s"], samples["q_BN"], samples["omega_BN_B"], scn["attitude.q_d"])
    return m, samples
