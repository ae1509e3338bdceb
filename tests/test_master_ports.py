"""The master's fast FMI calls (orchestrator/cosim/fmi_component.py): RealPort and FmuComponent.do_step call the
C functions without ctypes argtypes, on arguments bound once. Checked against FMPy's own typed calls: the same
values (bit for bit), the same instance, and a failing call still raises FmuError with the FMU's message and
status, for reads, writes and steps."""
from __future__ import annotations

import math

import numpy as np
import pytest

from orchestrator.cosim.fmi_component import FmuComponent, FmuError
from orchestrator.fmi_export.fmu_build import fmu_path

DYN_OUT = [f"q_BN_{c}" for c in "wxyz"] + [f"omega_BN_B_{c}" for c in "xyz"] + [f"b_B_{c}" for c in "xyz"] + \
    ["alt_m", "lat_deg"]
M_CMD = [f"m_cmd_B_{c}" for c in "xyz"]


def test_real_port_values_equal_fmpys_typed_calls(fmu_dir):
    comp = FmuComponent(fmu_path("dynamics", fmu_dir), "ports_dyn", log_level="none")
    try:
        comp.initialize({})
        out, m_in = comp.real_port(DYN_OUT), comp.real_port(M_CMD)
        rng = np.random.default_rng(5)
        t = 0.0
        for k in range(40):
            m = [float(x) for x in rng.uniform(-0.04, 0.04, 3)]
            m_in.set(m)
            assert comp.fmu.getReal(comp.refs(M_CMD)) == m          # written to this instance
            comp.do_step(t, 10.0)
            t += 10.0
            got = out.get()
            assert type(got) is list and all(type(x) is float for x in got)
            assert np.asarray(got).tobytes() == np.asarray(comp.fmu.getReal(comp.refs(DYN_OUT))).tobytes()
            assert out.get() == got and out.get() is not got              # a copy, not the buffer
    finally:
        comp.close()


def test_failing_fast_calls_raise_fmu_error_with_the_fmus_message(fmu_dir):
    comp = FmuComponent(fmu_path("pd", fmu_dir), "ports_pd", log_level="none")
    try:
        comp.initialize({})
        with pytest.raises(FmuError, match=r"doStep at t = 5.0 s: .*the previous step ended at 0 s") as exc:
            comp.do_step(5.0, 10.0)
        assert exc.value.status == 3
    finally:
        comp.close()
    comp = FmuComponent(fmu_path("pd", fmu_dir), "ports_pd2", log_level="none")
    try:
        comp.initialize({})
        port_in = comp.real_port([f"q_BN_{c}" for c in "wxyz"] + [f"omega_BN_B_{c}" for c in "xyz"])
        port_out = comp.real_port([f"m_cmd_B_{c}" for c in "xyz"])
        port_in.set([1.0, 0.0, 0.0, 0.0, math.nan, 0.0, 0.0])             # accepted; the sample at the get fails
        with pytest.raises(FmuError, match=r"fmi2GetReal: .*omega_BN_B=\[nan, 0.0, 0.0\]: must be finite") as exc:
            port_out.get()
        assert exc.value.status == 3 and exc.value.call == "fmi2GetReal"
        with pytest.raises(FmuError, match="fmi2SetReal") as exc:      # the instance is in error now
            port_in.set([1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
        assert exc.value.status >= 3
    finally:
        comp.close()
