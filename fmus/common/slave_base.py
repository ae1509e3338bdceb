"""Thin pythonfmu base class shared by every FMU of the project (no physics here).

What it adds to ``pythonfmu.Fmi2Slave``:

* ``add_real`` / ``add_vector`` / ``add_string`` / ``add_boolean`` register a
  variable together with its unit and description; values live in
  ``self.values`` (name → value).
* ``to_xml`` completes pythonfmu's model description so that it passes
  ``fmpy validate``: ``UnitDefinitions`` and a ``unit`` attribute on every Real,
  and the ``ModelStructure/InitialUnknowns`` that FMI 2.0 requires for outputs
  whose initial is ``calculated``.
* ``guarded`` turns a ``ValueError`` from model code into an fmi2Error with a
  log message through the FMI logger, instead of crashing the host.
"""
from __future__ import annotations

import math
import traceback
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Real, String
from pythonfmu.enums import Fmi2Initial, Fmi2Status

#: SI base-unit exponents of every unit the project uses (FMI 2.0 BaseUnit).
UNIT_BASES = {
    "1": {},
    "s": {"s": 1},
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "rad/s": {"rad": 1, "s": -1},
    "1/s": {"s": -1},
    "1/s2": {"s": -2},
    "rad": {"rad": 1},
    "deg": {"rad": 1, "factor": 0.017453292519943295},
    "T": {"kg": 1, "s": -2, "A": -1},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "A.m2": {"A": 1, "m": 2},
    "kg.m2": {"kg": 1, "m": 2},
    "kg/m3": {"kg": 1, "m": -3},
    "m2": {"m": 2},
    "W/m2": {"kg": 1, "s": -3},
}

COMPONENTS = {3: ("x", "y", "z"), 4: ("w", "x", "y", "z")}


class ModelInputError(ValueError):
    """Bad parameter or input; the message names the variable and its value."""


class CubeSatSlave(Fmi2Slave):
    """Base class of the project's FMUs."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.values: dict = {}
        self.units: dict = {}
        self.failed = False
        self.failure = ""

    # -- registration ---------------------------------------------------------
    def add_real(self, name, unit, description, causality, start=0.0, variability=None, initial=None):
        if unit not in UNIT_BASES:
            raise KeyError(f"unit {unit!r} of {name} is not in UNIT_BASES")
        if variability is None:
            variability = {
                Fmi2Causality.parameter: Fmi2Variability.fixed,
                Fmi2Causality.input: Fmi2Variability.continuous,
                Fmi2Causality.output: Fmi2Variability.continuous,
            }.get(causality, Fmi2Variability.continuous)
        if causality == Fmi2Causality.parameter and initial is None:
            initial = Fmi2Initial.exact
        self.values[name] = float(start)
        self.units[name] = unit
        self.register_variable(
            Real(
                name,
                causality=causality,
                variability=variability,
                initial=initial,
                description=description,
                getter=lambda n=name: self._get_value(n),
                setter=None if causality == Fmi2Causality.output else (lambda v, n=name: self._set_value(n, v)),
            )
        )

    def add_vector(self, prefix, unit, description, causality, start, variability=None):
        comps = COMPONENTS[len(start)]
        for c, s in zip(comps, start):
            self.add_real(f"{prefix}_{c}", unit, f"{description}, {c} component", causality, s, variability)

    def add_string(self, name, description, start):
        self.values[name] = str(start)
        self.register_variable(
            String(
                name,
                causality=Fmi2Causality.parameter,
                variability=Fmi2Variability.fixed,
                initial=Fmi2Initial.exact,
                description=description,
                getter=lambda n=name: self.values[n],
                setter=lambda v, n=name: self._set_value(n, v),
            )
        )

    def add_boolean(self, name, description, start):
        self.values[name] = bool(start)
        self.register_variable(
            Boolean(
                name,
                causality=Fmi2Causality.parameter,
                variability=Fmi2Variability.fixed,
                initial=Fmi2Initial.exact,
                description=description,
                getter=lambda n=name: self.values[n],
                setter=lambda v, n=name: self._set_value(n, bool(v)),
            )
        )

    # -- fast batched access (pythonfmu calls one getter per variable otherwise) ----
    def _real_names(self):
        names = getattr(self, "_vr_real_names", None)
        if names is None:
            names = {vr: v.name for vr, v in self.vars.items() if isinstance(v, Real)}
            self._vr_real_names = names
        return names

    def get_real(self, vrs):
        names = self._real_names()
        try:
            keys = [names[vr] for vr in vrs]
        except KeyError as exc:
            raise TypeError(f"Variable with valueReference={exc.args[0]} is not of type Real!") from None
        self.before_get()
        values = self.values
        return [float(values[k]) for k in keys]

    def set_real(self, vrs, values):
        names = self._real_names()
        store = self.values
        for vr, value in zip(vrs, values):
            name = names.get(vr)
            if name is None or self.vars[vr].causality == Fmi2Causality.output:
                raise TypeError(f"Variable with valueReference={vr} is not a settable Real")
            store[name] = value
        self.after_set(None)

    def _get_value(self, name):
        self.before_get()
        return self.values[name]

    def _set_value(self, name, value):
        self.values[name] = value
        self.after_set(name)

    def before_get(self):
        """Hook: bring outputs up to date before a get (controllers sample here)."""

    def after_set(self, name):
        """Hook: called after a variable was set."""

    def vector(self, prefix, n):
        return [float(self.values[f"{prefix}_{c}"]) for c in COMPONENTS[n]]

    def set_vector(self, prefix, vec):
        for c, v in zip(COMPONENTS[len(vec)], vec):
            self.values[f"{prefix}_{c}"] = float(v)

    def check_finite_inputs(self, names):
        for n in names:
            v = self.values[n]
            if not math.isfinite(v):
                raise ModelInputError(f"{n}={v!r}: input must be finite")

    # -- error handling -------------------------------------------------------
    def guarded(self, fn, *args):
        """Run fn; on a bad input log it through the FMI logger and signal fmi2Error."""
        if self.failed:
            self.log(f"{self.instance_name}: instance is in an error state after an earlier failure: "
                     f"{self.failure}", Fmi2Status.error)
            return False
        try:
            return fn(*args)
        except ValueError as exc:
            self.failed = True
            self.failure = str(exc)
            self.log(f"{self.instance_name}: {exc}", Fmi2Status.error)
            return False
        except Exception as exc:  # any other failure is a model error, still reported
            self.failed = True
            self.failure = repr(exc)
            self.log(f"{self.instance_name}: internal error {exc!r}\n{traceback.format_exc()}", Fmi2Status.error)
            return False

    # -- model description ------------------------------------------------------
    def to_xml(self, model_options=dict()) -> Element:
        root = super().to_xml(model_options)
        cs = root.find("CoSimulation")
        # UnitDefinitions directly after CoSimulation (FMI 2.0 schema order).
        used = sorted(set(self.units.values()))
        unit_defs = Element("UnitDefinitions")
        for u in used:
            ue = SubElement(unit_defs, "Unit", {"name": u})
            base = dict(UNIT_BASES[u])
            factor = base.pop("factor", None)
            attrib = {k: str(v) for k, v in base.items()}
            if factor is not None:
                attrib["factor"] = repr(factor)
            SubElement(ue, "BaseUnit", attrib)
        root.insert(list(root).index(cs) + 1, unit_defs)
        # Units on Real variables.
        mv = root.find("ModelVariables")
        for sv in mv.findall("ScalarVariable"):
            name = sv.get("name")
            real = sv.find("Real")
            if real is not None and name in self.units:
                real.set("unit", self.units[name])
        # InitialUnknowns: every output (their initial is 'calculated').
        ms = root.find("ModelStructure")
        outputs = [i + 1 for i, v in enumerate(self.vars.values()) if v.causality == Fmi2Causality.output]
        if outputs:
            iu = SubElement(ms, "InitialUnknowns")
            for idx in outputs:
                SubElement(iu, "Unknown", {"index": str(idx)})
        return root
