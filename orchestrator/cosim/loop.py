"""The co-simulation loop: one master for any system of components (FMUs or model code).

Scheduling rule
    The next communication point after t is the earliest of the next output-grid point
    k·output_step_s, every event time a component announces (an output named ``t_next_*_s``)
    and the end (``next_communication_point``). A controller's duty-cycle switch therefore
    falls exactly on a communication point, and the output grid is kept.

Coupling order (Gauss–Seidel in data-flow order)
    At each communication point t: read the outputs of the components without feed-through
    (their outputs at t are functions of their state: the dynamics); then, in a topological
    order of the connections between the feed-through components, set each one's inputs from
    the values already read at t and read its outputs (sensor, estimator, controller: each
    sees its upstream at t, not one step late); then set the inputs of the components without
    feed-through; record; step every component over [t, t + h] with its inputs held. A cycle
    among feed-through components (an algebraic loop) is an error.

``run_system`` runs a ``system.System``; ``run_scenario`` runs a scenario's default system
(dynamics + controller) and returns its trace and metrics. docs/architecture.md.
"""
from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fmus.common import interface
from fmus.common import quaternion as quat

from ..fmi_export.fmu_build import DEFAULT_OUT
from .adapters import EVENT_OUTPUT, make_adapter
from .metrics import Metrics, compute_metrics, error_angle_deg
from .system import PLANT, System, default_system
from .trace import Trace
from ..util.lazy import lazy_attribute

tqdm = lazy_attribute("tqdm", "tqdm")

__all__ = ["LoopResult", "RunResult", "run_system", "run_scenario", "run_result", "theta_row", "next_communication_point",
           "coupling_order", "STATE_RECORD"]

#: the plant's attitude and rate: what the metrics need (the fast path records only these)
STATE_RECORD = tuple(f"{PLANT}.{n}" for n in interface.names(PLANT, *interface.PLANT_STATE))
_Q_BN = interface.names(PLANT, "q_BN")
_OMEGA_BN_B = interface.names(PLANT, "omega_BN_B")


def next_communication_point(t, k_grid, dt_out, t_event, t_end, tol):
    """The next point after t: the earliest of the next grid point k·dt_out, t_event and t_end.

    Returns (t_next, k_grid). An event within ``tol`` of t is skipped (go on to the grid).
    """
    while (k_grid + 1) * dt_out <= t + tol:
        k_grid += 1
    t_next = min((k_grid + 1) * dt_out, t_event, t_end)
    if t_next - t <= tol:
        t_next = min((k_grid + 1) * dt_out, t_end)
    return t_next, k_grid


def coupling_order(adapters, connections) -> tuple[list[int], list[int]]:
    """(components without feed-through, feed-through components in data-flow order), as indices.

    Kahn's algorithm on the connections between feed-through components; ties keep the
    system's order. Raises ValueError on an algebraic loop.
    """
    index = {a.name: i for i, a in enumerate(adapters)}
    sources = [i for i, a in enumerate(adapters) if not a.feedthrough]
    ft = [i for i, a in enumerate(adapters) if a.feedthrough]
    deps = {i: set() for i in ft}
    for k in connections:
        s, d = index[k.src], index[k.dst]
        if d in deps and s in deps and s != d:
            deps[d].add(s)
        elif d in deps and s == d:
            raise ValueError(f"algebraic loop: {k.src}.{k.src_port} -> {k.dst}.{k.dst_port} within one "
                             "feed-through component")
    chain = []
    while deps:
        ready = [i for i in ft if i in deps and not deps[i]]
        if not ready:
            raise ValueError("algebraic loop between the feed-through components "
                             + ", ".join(adapters[i].name for i in deps))
        i = ready[0]
        chain.append(i)
        del deps[i]
        for d in deps.values():
            d.discard(i)
    return sources, chain


@dataclass
class LoopResult:
    """Recorded outputs of a run: ``columns`` (trace name → (N,) array, ``t_s`` first) and wall times (s)."""

    columns: dict
    wall_s: dict = field(default_factory=dict)


def _gather(spec):
    """Function building one component's input values from the outputs read at t.

    ``spec``: (component, position) per input. Runs of consecutive positions of one component are
    copied as slices (one run: the slice itself; two or three: the slices unpacked into a list).
    """
    runs = []                      # [component, first position, end]
    for a, b in spec:
        if runs and runs[-1][0] == a and runs[-1][2] == b:
            runs[-1][2] = b + 1
        else:
            runs.append([a, b, b + 1])
    if len(runs) == 1:
        (a, lo, hi), = runs
        return lambda ys: ys[a][lo:hi]
    if len(runs) == 2:
        (a, lo, hi), (c, lo2, hi2) = runs
        return lambda ys: [*ys[a][lo:hi], *ys[c][lo2:hi2]]
    if len(runs) == 3:
        (a, lo, hi), (c, lo2, hi2), (d, lo3, hi3) = runs
        return lambda ys: [*ys[a][lo:hi], *ys[c][lo2:hi2], *ys[d][lo3:hi3]]
    return lambda ys: [ys[a][b] for a, b in spec]


def _progress(total_s, enabled):
    if not enabled:
        return None
    return tqdm(total=round(total_s / 3600.0, 3), unit="h", desc="co-simulation", leave=False,
                bar_format="{l_bar}{bar}| {n:.2f}/{total:.2f} simulated h [{elapsed}<{remaining}]")


def run_system(system: System, t_end_s: float, output_step_s: float, record=None, on_row=None,
               progress: bool | None = None, coupling: str = "gauss-seidel", zero_start: bool = False) -> LoopResult:
    """Run a system from t = 0 to ``t_end_s`` (module docstring: scheduling rule and coupling order).

    Parameters
    ----------
    system : System
        Components (FMUs or model code) and connections.
    t_end_s : float
        End time (s).
    output_step_s : float
        Output grid (s); the loop adds the components' announced event times.
    record : iterable of str, optional
        Outputs to record, as ``component.port``; default every output of every component.
        A column is named after its port, or ``component.port`` where two components have an
        output of that name (the first in the system keeps the plain name).
    on_row : callable, optional
        ``on_row(t_s, row)`` at every communication point, ``row``: column name → value.
    progress : bool, optional
        Show a progress bar (default: when stderr is a terminal).
    coupling : {"gauss-seidel", "jacobi"}
        ``jacobi``: the fixed-step coupling of libcosim and most SSP importers, kept to compare
        with them value for value (tests/test_ssp_libcosim.py): every component reads the
        others' outputs of the previous point, on the output grid only (no event times), and
        initialises from its own start values.
    zero_start : bool
        With ``jacobi``: the first exchange gives every input 0 instead of the other components'
        initial outputs (what FMPy's SSP simulator does; tests/test_ssp_fmpy.py).

    Returns
    -------
    LoopResult
        ``columns`` (``t_s`` and the recorded outputs) and ``wall_s`` (per component, ``master``,
        ``logging``, ``total``).

    Examples
    --------
    >>> from orchestrator.cosim.scenario import load_scenario
    >>> from orchestrator.cosim.system import default_system
    >>> scn = load_scenario(controller="pd", hours=0.1)
    >>> r = run_system(default_system(scn, adapter="model"), 360.0, 10.0, record=STATE_RECORD)
    >>> list(r.columns)[:3], float(r.columns["t_s"][-1])
    (['t_s', 'q_BN_w', 'q_BN_x'], 360.0)
    """
    t_end = float(t_end_s)
    dt_out = float(output_step_s)
    if not (math.isfinite(t_end) and t_end > 0):
        raise ValueError(f"t_end_s={t_end_s!r}: must be > 0 s")
    if not (math.isfinite(dt_out) and dt_out > 0):
        raise ValueError(f"output_step_s={output_step_s!r}: must be > 0 s")
    if coupling not in ("gauss-seidel", "jacobi"):
        raise ValueError(f"coupling={coupling!r}: must be 'gauss-seidel' or 'jacobi'")
    t_wall0 = time.perf_counter()
    adapters = []
    try:
        for c in system.components:
            adapters.append(make_adapter(c))
        return _run(system, adapters, t_end, dt_out, record, on_row, progress, t_wall0, coupling == "jacobi",
                    zero_start)
    finally:
        for a in reversed(adapters):
            a.close()


def _run(system, adapters, t_end, dt_out, record, on_row, progress, t_wall0, jacobi, zero_start=False):
    n = len(adapters)
    index = {a.name: i for i, a in enumerate(adapters)}
    conns = system.resolve({a.name: (a.inputs, a.outputs) for a in adapters})
    sources, chain = coupling_order(adapters, conns)

    # recorded outputs and their column names
    if record is None:
        rec = [(i, p) for i, a in enumerate(adapters) for p in a.outputs]
    else:
        rec = []
        for r in record:
            comp, _, port = str(r).partition(".")
            if comp not in index or port not in adapters[index[comp]].outputs:
                raise ValueError(f"record: {r!r} is not an output (component.port)")
            rec.append((index[comp], port))
    seen, col_names = set(), []
    for i, p in rec:
        col_names.append(p if p not in seen else f"{adapters[i].name}.{p}")
        seen.add(p)
    events = [(i, p) for i, a in enumerate(adapters) for p in a.outputs if EVENT_OUTPUT.match(p)]

    # outputs each component must deliver at every point, in the component's own order
    need = [set() for _ in range(n)]
    for k in conns:
        need[index[k.src]].add(k.src_port)
    for i, p in rec + events:
        need[i].add(p)
    needed = [tuple(p for p in a.outputs if p in need[i]) for i, a in enumerate(adapters)]
    pos = [{p: j for j, p in enumerate(needed[i])} for i in range(n)]
    driven = [[] for _ in range(n)]
    for k in conns:
        driven[index[k.dst]].append(k)
    for i, a in enumerate(adapters):
        driven[i].sort(key=lambda k: a.inputs.index(k.dst_port))
    specs = [[(index[k.src], pos[index[k.src]][k.src_port]) for k in driven[i]] for i in range(n)]
    gathers = [_gather(s) if s else None for s in specs]

    # initialisation in data-flow order: each component starts from its upstream's initial outputs
    ys = [()] * n
    ready = [False] * n
    readers = [None] * n
    for i in sources + chain:
        start = {k.dst_port: ys[index[k.src]][pos[index[k.src]][k.src_port]] for k in driven[i]
                 if ready[index[k.src]] and not jacobi}
        adapters[i].initialize(start, 0.0, t_end)
        readers[i] = adapters[i].reader(needed[i]) if needed[i] else (lambda: ())
        ys[i] = readers[i]()
        ready[i] = True
    writers = [adapters[i].writer(tuple(k.dst_port for k in driven[i])) if driven[i] else None for i in range(n)]
    steppers = [(i, adapters[i].do_step) for i in sources + chain]
    chain_io = [(i, writers[i], gathers[i], readers[i]) for i in chain]
    src_read = [(i, readers[i]) for i in sources]
    src_write = [(writers[i], gathers[i]) for i in sources if writers[i] is not None]
    ev = [] if jacobi else [(i, pos[i][p]) for i, p in events]
    if jacobi:  # everyone reads first (the previous point's exchange), then everyone is set
        src_read = [(i, readers[i]) for i in sources + chain]
        src_write = [(writers[i], gathers[i]) for i in sources + chain if writers[i] is not None]
        chain_io = []
    writes_now = src_write
    if jacobi and zero_start:  # the first exchange gives zeros, the later ones the outputs
        writes_now = [(writers[i], (lambda ys, n=len(specs[i]): [0.0] * n)) for i in sources + chain
                      if writers[i] is not None]
    rec_pos = [[] for _ in range(n)]
    for c, (i, p) in enumerate(rec):
        rec_pos[i].append((c, pos[i][p]))
    recorded = [i for i in range(n) if rec_pos[i]]

    timers = [0.0] * n             # wall time per component (s), by index
    t_master = t_log = 0.0
    times = []
    logs = [[] for _ in range(n)]
    bar = _progress(t_end, sys.stderr.isatty() if progress is None else progress)
    t, k_grid = 0.0, 0
    tol = 1e-9 * max(1.0, t_end)
    clock = time.perf_counter
    while True:
        t0 = clock()
        for i, read in src_read:
            ys[i] = read()
            t1 = clock()
            timers[i] += t1 - t0
            t0 = t1
        for i, write, gather, read in chain_io:
            if write is not None:
                write(gather(ys))
            ys[i] = read()
            t1 = clock()
            timers[i] += t1 - t0
            t0 = t1
        for write, gather in writes_now:
            write(gather(ys))
        writes_now = src_write
        t1 = clock()
        times.append(t)
        for i in recorded:
            logs[i].append(ys[i])
        t2 = clock()
        t_master += t2 - t0
        if on_row is not None:
            row = {"t_s": t}
            for i in recorded:
                y = ys[i]
                for c, j in rec_pos[i]:
                    row[col_names[c]] = y[j]
            on_row(t, row)
            t_log += clock() - t2
        if t >= t_end - tol:
            break
        t2 = clock()
        t_ev = min([ys[i][j] for i, j in ev]) if ev else math.inf
        t_next, k_grid = next_communication_point(t, k_grid, dt_out, t_ev, t_end, tol)
        h = t_next - t
        t3 = clock()
        t_master += t3 - t2
        for i, step in steppers:
            step(t, h)
            t4 = clock()
            timers[i] += t4 - t3
            t3 = t4
        t = t_next
        if bar is not None:
            bar.update(round(t / 3600.0, 3) - bar.n)
    if bar is not None:
        bar.close()
    columns = {"t_s": np.array(times)}
    for i in recorded:
        arr = np.array(logs[i], dtype=float)
        for c, j in rec_pos[i]:
            columns[col_names[c]] = arr[:, j]
    columns = {"t_s": columns["t_s"], **{c: columns[c] for c in col_names}}
    wall = {**{a.name: timers[i] for i, a in enumerate(adapters)}, "master": t_master, "logging": t_log,
            "total": time.perf_counter() - t_wall0}
    return LoopResult(columns, wall)


@dataclass
class RunResult:
    """A scenario's run: its trace, the metrics (eqs 4.3–4.4) and wall times (s)."""

    trace: Trace
    metrics: Metrics
    wall_s: dict = field(default_factory=dict)
    #: detumbling fields (campaigns.runs.run_to_dir, with a bdot component), else None
    detumble: dict | None = None


def theta_row(q_d, on_row):
    """on_row with θ of the row's plant attitude added (the scalar form of metrics.error_angle_deg, one row at a
    time: fmus/common/quaternion.py error_angle_rad_scalar)."""
    q_d_unit = tuple(float(c) for c in quat.normalize(q_d))
    angle, q_names = quat.error_angle_rad_scalar, _Q_BN

    def row_with_theta(t, row):
        row["theta_deg"] = math.degrees(angle(q_d_unit, [row[n] for n in q_names]))
        on_row(t, row)
    return row_with_theta


def run_scenario(scn, fmu_dir: Path = DEFAULT_OUT, adapter: str = "fmu", controller_scn=None, record=None,
                 on_row=None, progress: bool | None = None, system: System | None = None,
                 coupling: str = "gauss-seidel", zero_start: bool = False) -> RunResult:
    """One closed-loop run of a scenario: its default system (dynamics + controller) through ``run_system``.

    Parameters
    ----------
    scn : Scenario
        The truth (plant) and the run settings (``run.hours``, ``run.output_step_s``).
    fmu_dir : path
        Where the FMUs are (``adapter="fmu"``).
    adapter : {"fmu", "model"}
        The FMUs through FMPy, or the model code they wrap (the fast path of the GA and the
        Monte Carlo; bit-identical trajectories).
    controller_scn : Scenario, optional
        What the controller is given (default ``scn``): ``system.default_system``.
    record : iterable of str, optional
        ``component.port`` outputs to trace (default all; ``STATE_RECORD``: q and ω only).
    on_row : callable, optional
        ``on_row(t_s, row)`` per communication point (e.g. rerun streaming); the row also
        carries ``theta_deg``.
    progress : bool, optional
        Progress bar (default: when stderr is a terminal).
    system : System, optional
        Run this system instead of the default one (e.g. with a sensor between plant and
        controller); it must have a ``dynamics`` component.
    coupling : {"gauss-seidel", "jacobi"}
        See ``run_system`` (also ``zero_start``).

    Returns
    -------
    RunResult
        ``trace`` (columns ``t_s``, the recorded outputs, ``theta_deg``), ``metrics``, ``wall_s``.

    Examples
    --------
    >>> from orchestrator.cosim.scenario import load_scenario
    >>> r = run_scenario(load_scenario(controller="pd", hours=0.5), adapter="model")
    >>> r.metrics.t_f <= 1800.0
    True
    """
    if system is None:
        system = default_system(scn, adapter, fmu_dir, controller_scn)
    q_d = scn["attitude.q_d"]
    res = run_system(system, float(scn["run.hours"]) * 3600.0, float(scn["run.output_step_s"]), record=record,
                     on_row=theta_row(q_d, on_row) if on_row is not None else None, progress=progress,
                     coupling=coupling, zero_start=zero_start)
    ctrl = scn.controller if controller_scn is None else controller_scn.controller
    return run_result(res, q_d, {"controller": ctrl, "scenario": scn.source}, omega_def=scn["metrics.omega_ave"])


def run_result(res: LoopResult, q_d, meta: dict, omega_def: str = "norm") -> RunResult:
    """Trace (with ``theta_deg``) and metrics (eqs 4.3–4.4) of a loop result whose columns hold q_BN_*, omega_BN_B_*;
    ``omega_def``: the ω_ave reading (``metrics.omega_ave``, cosim/metrics.py)."""
    cols = res.columns
    q = np.column_stack([cols[n] for n in _Q_BN])
    w = np.column_stack([cols[n] for n in _OMEGA_BN_B])
    cols["theta_deg"] = error_angle_deg(q, q_d)
    metrics = compute_metrics(cols["t_s"], q, w, q_d, omega_def=omega_def)
    return RunResult(Trace(cols, units={"theta_deg": "deg"}, meta=meta), metrics, res.wall_s)
