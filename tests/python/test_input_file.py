"""`cosim run --input` against fmpy 0.3.32 on the same input file: the value each input holds
at each communication point is the double fmpy sets there, bit for bit (fmpy's
`Input.interpolate`, as its Co-Simulation loop applies it before each step, and what a real
`simulate_fmu` run set, read back from the FMU).

The FMUs echo their inputs: the test Feedthrough's `y = k u + offset` with k = 1 and
offset = 0, and the Reference FMU Feedthrough (from the corpus beside the checkout, with an
input of every FMI 2.0 type; skipped when the corpus is absent, failed then under CI=true).

cosim sets the inputs of t_k before it reads the outputs of t_k, so its row t_k shows them;
fmpy samples right after the step from t_k, before it applies the inputs of t_(k+1), so the
values it applied at t_k appear in its row t_(k+1).
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.simulation import Input
from fmpy.util import read_csv

from binaries import cosim_binary
from conftest import ROOT, fmu_path

REFERENCE = ROOT.parent / "shared" / "fmus" / "reference-fmus" / "2.0" / "Feedthrough.fmu"

STOP, STEP = 2.0, 0.1
# Every change on a grid point, so fmpy (which shortens a step to reach an input event
# when the FMU allows it) runs on the same grid as cosim.
TEST_INPUT = """\
"time","u"
0.15,1.5
0.3,-2.0
0.5,4.0
0.5,10.0
0.72,3.3
1.3,-0.7
1.3,2.25
1.85,1e-3
"""

REFERENCE_INPUT = """\
"time","Float64_continuous_input","Float64_discrete_input","Int32_input","Boolean_input","Enumeration_input"
0,0.25,0.5,-3,0,1
0.5,1,1.5,4,1,2
0.5,2,2.5,5,0,1
1.2,3.3,-7.25,-2147483648,1,2
1.7,-1,1e300,2147483647,0,1
"""


def cosim(fmu: Path, input_file: Path, out: Path) -> np.ndarray:
    done = subprocess.run(
        [str(cosim_binary()), "run", str(fmu), "--stop", repr(STOP), "--step", repr(STEP),
         "--input", str(input_file), "--out", str(out)],
        capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return np.genfromtxt(out, delimiter=",", names=True, deletechars="")


def fmpy_applied(signals: np.ndarray, name: str, discrete: bool, times) -> list[float]:
    """What fmpy's simulateCS sets `name` to at each time: Input.apply(after_event=True)."""
    table = np.stack([signals[name]])
    return [float(Input.interpolate(t, signals["time"], table, discrete=discrete,
                                    after_event=True)[0][0]) for t in times]


def bits(values) -> list[str]:
    return [float(v).hex() for v in values]


def test_continuous_input_values_are_fmpys(tmp_path):
    fmu = fmu_path("test/Feedthrough.fmu")
    input_file = tmp_path / "in.csv"
    input_file.write_text(TEST_INPUT)
    ours = cosim(fmu, input_file, tmp_path / "r.csv")
    times = ours["time"]
    assert len(times) == 21
    signals = read_csv(input_file)
    assert bits(ours["y"]) == bits(fmpy_applied(signals, "u", False, times))
    # A real fmpy run reads back what it set at t_k in its row t_(k+1).
    run = simulate_fmu(str(fmu), start_time=0.0, stop_time=STOP, step_size=STEP,
                       output_interval=STEP, input=signals, output=["u"])
    assert bits(run["time"]) == bits(times)
    assert bits(ours["y"][:-1]) == bits(run["u"][1:])
    # The interpolation is not trivial here: some values need fmpy's formula to the bit.
    textbook = []
    t_rows, v_rows = signals["time"], signals["u"]
    for t in times[1:-1]:
        i = int(np.searchsorted(t_rows, t)) - 1
        if 0 <= i < len(t_rows) - 1 and t_rows[i] < t < t_rows[i + 1]:
            t0, t1, v0, v1 = t_rows[i], t_rows[i + 1], v_rows[i], v_rows[i + 1]
            textbook.append(float(v0 + (v1 - v0) * (t - t0) / (t1 - t0)) !=
                            float(ours["y"][list(times).index(t)]))
    assert any(textbook)


def test_every_input_type_of_the_reference_feedthrough_is_fmpys(tmp_path):
    if not REFERENCE.exists():
        message = f"the Reference FMUs are not beside the checkout ({REFERENCE})"
        if os.environ.get("CI") == "true":
            pytest.fail(message + "; under CI=true they are required")
        pytest.skip(message)
    input_file = tmp_path / "in.csv"
    input_file.write_text(REFERENCE_INPUT)
    ours = cosim(REFERENCE, input_file, tmp_path / "r.csv")
    times = ours["time"]
    signals = read_csv(input_file)
    columns = {
        "Float64_continuous": False,
        "Float64_discrete": True,
        "Int32": True,
        "Boolean": True,
        "Enumeration": True,
    }
    run = simulate_fmu(str(REFERENCE), start_time=0.0, stop_time=STOP, step_size=STEP,
                       output_interval=STEP, input=signals,
                       output=[f"{c}_input" for c in columns])
    assert bits(run["time"]) == bits(times)
    for column, discrete in columns.items():
        echoed = ours[f"{column}_output"]
        expected = fmpy_applied(signals, f"{column}_input", discrete, times)
        if column in ("Int32", "Boolean", "Enumeration"):
            # fmpy casts the table to the setter's C type.
            expected = [float(int(v)) for v in expected]
        assert bits(echoed) == bits(expected), column
        assert bits(echoed[:-1]) == bits(run[f"{column}_input"][1:].astype(float)), column
