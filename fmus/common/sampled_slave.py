"""pythonfmu base of the sampled-model FMUs (sensors, estimator): lazy evaluation, time checks, state.

Semantics (the controllers', docs/fmu_semantics.md): outputs at a communication point t
depend on the inputs set at t (direct feedthrough). A get after a set evaluates the model
at t (fmus/common/sampling.py: Tentative — re-evaluating at the same t never consumes noise
twice); ``do_step(t, h)`` finalises the evaluation at t and moves to t + h, where the next
get (after the host has set the inputs for t + h) evaluates again. No physics here.

Subclasses name their rows of the interface table (``kind``, fmus/common/interface.py):
every row is registered in table order; the inputs and outputs that carry a model ``key``
are the model's ``evaluate`` arguments (in order) and the ``output_floats()`` entries copied
into the FMU variables (size 1: a scalar variable named prefix; 3/4: prefix_x… /
prefix_w…). ``parameter_starts`` gives the model's parameter defaults; the model is built
in ``model_from_values``; ``model_inputs`` returns the model's ``evaluate`` arguments.

Per communication point this is Python around the model (docs/results_estimation.md, Speed):
the inputs are read by one itemgetter and passed as floats / tuples of floats; the model's
``output_floats()`` (the same values as its ``outputs()``, tuples instead of arrays) is copied
without numpy; ``do_step`` checks the inputs' finiteness in one pass (Σ x·0 is 0 exactly when
every x is finite: x·0 is ±0 then, NaN otherwise) and names the bad input only when one is not.
"""
from __future__ import annotations

import operator

from .interface import INTERFACES
from .slave_base import CubeSatSlave, ModelInputError


class SampledModelSlave(CubeSatSlave):
    #: row set of the interface table (INTERFACES)
    kind: str = ""
    #: description placeholders of the rows (e.g. the model's enum values)
    description_fields: dict = {}

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.model = None
        self._dirty = True
        rows = INTERFACES[self.kind]
        self.INPUTS = tuple(p for p in rows if p.causality == "input" and p.key is not None)
        self.OUTPUTS = tuple(p for p in rows if p.causality == "output" and p.key is not None)
        self._all_in_names = tuple(n for p in self.INPUTS for n in p.names)
        # one itemgetter for every input variable, and one cutting its tuple into the model's arguments: an index
        # per scalar input, a slice per vector
        self._get_inputs = operator.itemgetter(*self._all_in_names) if len(self._all_in_names) > 1 else \
            (lambda v, n=self._all_in_names[0]: (v[n],))
        keys, i = [], 0
        for p in self.INPUTS:
            keys.append(i if p.size == 1 else slice(i, i + p.size))
            i += p.size
        self._cut = operator.itemgetter(*keys) if len(keys) > 1 else (lambda x, k=keys[0]: (x[k],))
        # (model key, variable name) of the scalar outputs and (model key, variable names) of the vector outputs
        self._out_scalars = tuple((p.key, p.name) for p in self.OUTPUTS if p.size == 1)
        self._out_vectors = tuple((p.key, tuple(p.names)) for p in self.OUTPUTS if p.size != 1)
        self.add_ports(rows, self.parameter_starts(), **self.description_fields)

    # -- to be provided ------------------------------------------------------------
    def parameter_starts(self) -> dict:
        """Start values of the parameters: the model code's defaults (row name → value)."""
        raise NotImplementedError

    def model_from_values(self, values):
        raise NotImplementedError

    # -- inputs/outputs ------------------------------------------------------------
    def _input_names(self):
        return self._all_in_names

    def model_inputs(self) -> tuple:
        """The model's ``evaluate`` arguments: a float per scalar input, a tuple of floats per vector."""
        return self._cut(tuple(map(float, self._get_inputs(self.values))))

    def publish(self):
        model = self.model
        model.evaluate(self.time, self.model_inputs())
        out = model.output_floats()                       # outputs() as floats / tuples of floats (no arrays)
        v = self.values
        update = v.update
        for key, n in self._out_vectors:
            update(zip(n, out[key]))
        for key, n in self._out_scalars:
            v[n] = float(out[key])
        self._dirty = False

    def after_set(self, name):
        self._dirty = True

    def before_get(self):
        if self._dirty and self.model is not None and not self.failed:
            try:
                self.publish()
            except ValueError:
                self._dirty = True  # reported by the next do_step with fmi2Error

    # -- FMU state -------------------------------------------------------------------
    def has_model(self):
        return self.model is not None

    def build_model(self):
        self.model = self.model_from_values(self.values)
        self._dirty = True

    def drop_model(self):
        self.model = None
        self._dirty = True

    def model_state(self):
        return {"model": self.model.get_state(), "dirty": self._dirty}

    def restore_model_state(self, state):
        self.model.set_state(state["model"])
        self._dirty = bool(state["dirty"])

    # -- stepping ----------------------------------------------------------------------
    def do_step(self, current_time, step_size):
        return self.guarded(self._do_step, current_time, step_size)

    def _do_step(self, current_time, step_size):
        if self.model is None:
            raise ModelInputError("do_step called before initialisation")
        self.check_step(current_time, step_size)
        # one pass over the inputs (the sum of x·0 is 0 exactly when every x is finite: ±0 each, else NaN); the
        # named check (its message) only when one is not
        if sum(map((0.0).__mul__, self._get_inputs(self.values))) != 0.0:
            self.check_finite_inputs(self._input_names())
        if self._dirty:
            self.publish()
        self.time = float(current_time) + float(step_size)
        self._dirty = True
        return True
