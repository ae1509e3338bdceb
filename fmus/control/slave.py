"""FMU wrapper shared by the three controller FMUs (no control logic here).

Sampling semantics (docs/fmu_semantics.md): the dipole output at a
communication point t is the value held over [t, next point). It depends on the
inputs set at t when t is a measurement instant, so a master reads the plant,
sets these inputs, then reads the dipole (Gauss–Seidel, controller first). A
get after a set re-samples; ``do_step(t, h)`` finalises the sample at t and
advances the duty cycle to t + h.

FMU state: the controller's duty-cycle phase, held dipole and last measurement
(``SampledController.get_state()``), the pending-resample flag and every
variable value (see CubeSatSlave). Logging: a parameter summary at
initialisation (``logInit``) and one line per measurement (``logEvents``),
both debug messages (status OK).
"""
from __future__ import annotations

from operator import itemgetter

from pythonfmu.enums import Fmi2Status

from ..common.interface import INERTIA_RANGE_KGM2, INTERFACES, MAX_DIPOLE_AM2, MAX_PHASE_S
from ..common.slave_base import CubeSatSlave, ModelInputError
from .sampled_controller import Q_DESIRED_DEFAULT, _State

#: parameter ranges shared by the controllers (the interface table's; re-exported)
#: one component of a logged vector (format(c, ".9g"))
_FMT_9G = "{:.9g}".format

__all__ = ["ControllerSlave", "INERTIA_RANGE_KGM2", "MAX_PHASE_S", "MAX_DIPOLE_AM2"]


class ControllerSlave(CubeSatSlave):
    """Registers a controller's rows of the interface table (``kind``); subclasses give the law's start values."""

    #: row set of the interface table (fmus/common/interface.py INTERFACES): the shared rows, then the law's
    kind = ""
    default_t_on_s = 50.0
    default_t_off_s = 20.0
    #: default of the error_sign parameter (docs/control_conventions.md)
    default_error_sign = "shortest"
    state_types = (_State,)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.time = 0.0
        self.controller = None
        self._zero_field_warned = False
        self._dirty = True
        rows = INTERFACES[self.kind]
        #: the measured inputs (interface rows), in the order controller.sample takes them
        self.inputs = tuple(p for p in rows if p.causality == "input")
        names = [n for p in self.inputs for n in p.names]
        self._input_values = itemgetter(*names) if len(names) > 1 else (lambda v, n=names[0]: (v[n],))
        ends = [sum(p.size for p in self.inputs[:i + 1]) for i in range(len(self.inputs))]
        self._input_slices = tuple(zip([0] + ends[:-1], ends))
        #: the inputs are what SampledController.sample_flat takes (q_BN, omega_BN_B, b_B): one flat tuple
        self._flat_inputs = tuple((p.name, p.size) for p in self.inputs) == (("q_BN", 4), ("omega_BN_B", 3),
                                                                             ("b_B", 3))
        #: False for a controller without an attitude target (B-dot): no q_d, error_sign, q_err, theta_err, tau_des
        self.pointing = any(p.name == "q_d" for p in rows)
        starts = {"q_d": Q_DESIRED_DEFAULT, "t_on_s": self.default_t_on_s, "t_off_s": self.default_t_off_s,
                  "error_sign": self.default_error_sign, **self.law_starts()}
        self.add_ports(rows, starts)

    # -- to be provided by each controller -------------------------------------
    def law_starts(self) -> dict:
        """Start values of the law's parameters: the model code's defaults (row name → value)."""
        return {}

    def controller_from_values(self, values):
        """The model-code controller built from the FMU parameter values (each law module's
        ``controller_from_values``, shared with the model-code adapter (orchestrator/cosim/adapters.py))."""
        raise NotImplementedError

    def extra_outputs(self, outputs: dict):
        """Copy law-specific diagnostics (e.g. fuzzy gains) into self.values."""

    # -- lifecycle ----------------------------------------------------------------
    def publish(self):
        self._sample()

    # -- FMU state ------------------------------------------------------------------
    def has_model(self):
        return self.controller is not None

    def build_model(self):
        self.controller = self.controller_from_values(self.values)

    def drop_model(self):
        self.controller = None
        self._dirty = True

    def model_state(self):
        return {"controller": self.controller.get_state(), "dirty": self._dirty,
                "zero_field_warned": self._zero_field_warned}

    def restore_model_state(self, state):
        self.controller.set_state(state["controller"])
        self._dirty = bool(state["dirty"])
        self._zero_field_warned = bool(state["zero_field_warned"])
        self._published_key = None  # the restored outputs are in self.values; publish anew on change

    def _inputs(self):
        vals = self._input_values(self.values)
        return tuple([float(x) for x in vals[a:b]] for a, b in self._input_slices)

    def _sample(self):
        st = self.controller.state
        before = (st.last_cycle, st.t_measured_s, st.measured_inputs)
        if self._flat_inputs:
            self.controller.sample_flat(self.time, self._input_values(self.values))
        else:
            self.controller.sample(self.time, *self._inputs())
        st = self.controller.state
        measured = (st.last_cycle, st.t_measured_s, st.measured_inputs) != before
        if measured:
            self._log_measurement(st, redone=st.last_cycle == before[0])
        # outputs change only at a measurement or a switch: skip the copy otherwise
        key = (measured, st.m_cmd_B is st.m_on_B, st.t_next_switch_s)
        if not measured and key == getattr(self, "_published_key", None):
            return
        self._published_key = (False,) + key[1:]
        out = self.controller.outputs()
        self.set_vector("m_cmd_B", out["m_cmd_B"])
        if self.pointing:
            self.set_vector("q_err", out["q_err"])
            self.values["theta_err_deg"] = out["theta_err_deg"]
            self.set_vector("tau_des_B", out["tau_des_B"])
        self.values["t_next_switch_s"] = out["t_next_switch_s"]
        self.extra_outputs(out)
        if self.controller.state.zero_field and not self._zero_field_warned:
            self._zero_field_warned = True
            self.log(f"{self.instance_name}: b_B = 0 at t = {self.time} s (no field measured yet): "
                     "dipole set to zero", Fmi2Status.warning)

    @staticmethod
    def _fmt_vector(x):
        return "[" + ", ".join(map(_FMT_9G, x)) + "]"

    def describe_measurement(self, st) -> str:
        """The inputs and results of a measurement for the logEvents line (controllers may override)."""
        v = self._fmt_vector
        q, w, b = st.measured_inputs[:4], st.measured_inputs[4:7], st.measured_inputs[7:]
        gains = "".join(f", {k} = {val:.6g}" for k, val in sorted(st.diag.items()) if isinstance(val, float))
        return (f"q_BN = {v(q)}, omega_BN_B = {v(w)} rad/s, b_B = {v(b)} T -> "
                f"theta_err = {st.theta_err_deg:.6g} deg, tau_des_B = {v(st.tau_des_B)} N.m, "
                f"m_on_B = {v(st.m_on_B)} A.m2{gains}")

    def _log_measurement(self, st, redone):
        self.log_debug(f"t = {self.time!r} s: {'measurement redone (fresher inputs)' if redone else 'measurement'} "
                       f"of cycle {st.last_cycle}: {self.describe_measurement(st)}; "
                       f"next switch at {st.t_next_switch_s!r} s")

    def after_set(self, name):
        self._dirty = True

    def before_get(self):
        if self._dirty and self.controller is not None and not self.failed:
            self._dirty = False
            self._sample()  # a NaN/inf input raises ModelInputError: fmi2Error of this fmi2GetReal

    def do_step(self, current_time, step_size):
        return self.guarded(self._do_step, current_time, step_size)

    def _do_step(self, current_time, step_size):
        if self.controller is None:
            raise ModelInputError("do_step called before initialisation")
        self.check_step(current_time, step_size)
        self.time = float(current_time)
        if self._dirty:  # inputs set since the last sample at this instant
            self._sample()
        self.time = float(current_time) + float(step_size)
        # Outputs at t + h are sampled lazily, at the next get or step, with the inputs the
        # master sets for t + h (a measurement instant then sees the state at that instant).
        self._dirty = True
        return True
