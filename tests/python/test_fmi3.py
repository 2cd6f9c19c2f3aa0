"""The FMI 3.0 FMUs (target/fmu/fmi3) in fmpy: its validator finds no problem, they describe
the same variables as their FMI 2.0 twins, and fmpy's simulate_fmu of each gives its FMI 2.0
twin's results bit for bit (same model code behind both layers), with inputs driving it and
parameters changed from their start values."""

import zipfile

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.ssp.ssd import read_ssd
from fmpy.validation import validate_fmu

from conftest import fmu_path

NAMES = ("TwoLinkArm", "BacksteppingSMC")


def twins(name):
    return fmu_path(f"{name}.fmu"), fmu_path(f"fmi3/{name}.fmu")


@pytest.mark.parametrize("name", NAMES)
def test_fmpy_validation_finds_no_problem(name):
    _, fmi3 = twins(name)
    assert validate_fmu(str(fmi3)) == []
    md = read_model_description(str(fmi3), validate=True)
    assert md.fmiVersion == "3.0"
    assert md.coSimulation.modelIdentifier == name
    # The arm is a Model Exchange FMU too (test_model_exchange.py), the controller is not.
    assert (md.modelExchange is not None) == (name == "TwoLinkArm")
    assert md.scheduledExecution is None
    with zipfile.ZipFile(fmi3) as z:
        assert f"binaries/x86_64-linux/{name}.so" in z.namelist()


@pytest.mark.parametrize("name", NAMES)
def test_same_variables_names_units_and_defaults_as_the_fmi2_twin(name):
    fmi2, fmi3 = twins(name)
    md2 = read_model_description(str(fmi2))
    md3 = read_model_description(str(fmi3))
    real = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}

    def row(v, version):
        kind = real[v.type] if version == 2 else v.type
        return (v.name, v.valueReference, kind, v.causality, v.variability, v.initial,
                v.start, v.unit)

    vars2 = [row(v, 2) for v in md2.modelVariables]
    vars3 = [row(v, 3) for v in md3.modelVariables if v.name != "time"]
    assert vars3 == vars2
    time = [v for v in md3.modelVariables if v.causality == "independent"]
    assert [v.name for v in time] == ["time"]
    assert md3.instantiationToken == md2.guid
    outputs2 = {u.variable.name: sorted(d.name for d in u.dependencies) for u in md2.outputs}
    outputs3 = {u.variable.name: sorted(d.name for d in u.dependencies) for u in md3.outputs}
    assert outputs3 == outputs2


def plant_input():
    t = np.linspace(0.0, 2.0, 201)
    return np.array(
        list(zip(t, 30.0 + 5.0 * np.sin(3 * t), 5.0 * np.cos(t), 0.5 * t)),
        dtype=[("time", np.float64), ("tau1", np.float64), ("tau2", np.float64),
               ("tau_d1", np.float64)],
    )


def controller_input():
    t = np.linspace(0.0, 2.0, 201)
    return np.array(
        list(zip(t, 0.5 - 0.1 * t, -0.5 + 0.2 * t, 0.3 * np.cos(t), 0.5 * np.sin(2 * t))),
        dtype=[("time", np.float64), ("q1", np.float64), ("q2", np.float64),
               ("dq1", np.float64), ("dq2", np.float64)],
    )


CASES = {
    "TwoLinkArm": (plant_input, {"m2": 3.0, "q1_0": 0.2, "dist_w": 2.0}),
    "BacksteppingSMC": (controller_input, {"variant": 3, "k2": 30.0, "lambda": 60.0}),
}


@pytest.mark.parametrize("name", NAMES)
def test_simulate_fmu_equals_the_fmi2_twin_bit_for_bit(name):
    fmi2, fmi3 = twins(name)
    make_input, parameters = CASES[name]
    runs = [
        simulate_fmu(str(f), stop_time=2.0, output_interval=1e-3, input=make_input(),
                     start_values=dict(parameters))
        for f in (fmi2, fmi3)
    ]
    r2, r3 = runs
    assert r3.dtype.names == r2.dtype.names
    assert len(r2) == len(r3) == 2001 and r3["time"][-1] == 2.0
    for column in r2.dtype.names:
        a, b = np.asarray(r2[column], np.float64), np.asarray(r3[column], np.float64)
        assert np.array_equal(a.view(np.uint64), b.view(np.uint64)), column
    # The comparison means something: the inputs and parameters moved the outputs.
    default = simulate_fmu(str(fmi3), stop_time=2.0, output_interval=1e-3)
    first_output = r2.dtype.names[1]
    assert np.max(np.abs(default[first_output] - r3[first_output])) > 1e-3


def test_fmi3_system_has_the_components_connections_and_sets_of_the_fmi2_one():
    ssp2, ssp3 = fmu_path("ArmControl.ssp"), fmu_path("fmi3/ArmControl.ssp")
    ssd2, ssd3 = read_ssd(str(ssp2), validate=True), read_ssd(str(ssp3), validate=True)

    def shape(ssd):
        return (
            sorted((e.name, e.source) for e in ssd.system.elements),
            sorted((c.startElement, c.startConnector, c.endElement, c.endConnector)
                   for c in ssd.system.connections),
        )

    assert shape(ssd3) == shape(ssd2)
    with zipfile.ZipFile(ssp2) as z2, zipfile.ZipFile(ssp3) as z3:
        sets2 = {n: z2.read(n) for n in z2.namelist() if n.endswith(".ssv")}
        sets3 = {n: z3.read(n) for n in z3.namelist() if n.endswith(".ssv")}
        assert sets3 == sets2 and len(sets3) == 4
        assert z3.read("resources/TwoLinkArm.fmu") == fmu_path("fmi3/TwoLinkArm.fmu").read_bytes()
        with zipfile.ZipFile(z3.open("resources/BacksteppingSMC.fmu")) as inner:
            md = inner.read("modelDescription.xml").decode()
            assert 'fmiVersion="3.0"' in md
