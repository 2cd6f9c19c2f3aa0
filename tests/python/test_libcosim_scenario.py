"""Scenarios against libcosim's scenario manager (libcosimpy, pinned in requirements.txt)
on the arm, run as libcosim runs it (`--algorithm jacobi --constant-step`).

What libcosim does differently, and these tests pin: it applies an action on an output to
the values it reads after the component's next step, so an output action (and its reset)
acts one base step later than ours; and its observer shows an input as it was before the
point's actions, one row later than our rows, which show the value the step from that point
uses. With the output events of our file one step later, the runs agree to rounding. The
same holds for an input a connection drives: both show the value the FMU was given, with the
action applied, ours one row earlier.
"""

from __future__ import annotations

import json
import shutil
import zipfile

import numpy as np

from conftest import fmu_path
from test_libcosim_rates import PAIR_SSD, cosim_rows, libcosim_rows

H = 0.001
STEPS = 200
COLUMNS = ["plant.q1", "plant.dq2", "plant.tau_d1", "controller.tau2"]


def events(output_shift: float):
    """A disturbance stepped on the plant's input from 0.05 to 0.12 s, and a bias on the
    controller's torque output from 0.08 to 0.14 s (later by `output_shift`)."""
    return {"events": [
        {"time": 0.05, "model": "plant", "variable": "tau_d1", "action": "override",
         "value": 50.0},
        {"time": 0.12, "model": "plant", "variable": "tau_d1", "action": "reset"},
        {"time": round(0.08 + output_shift, 9), "model": "controller", "variable": "tau2",
         "action": "bias", "value": 20.0},
        {"time": round(0.14 + output_shift, 9), "model": "controller", "variable": "tau2",
         "action": "reset"},
    ], "end": 0.16}


def test_the_arm_under_a_scenario_is_libcosims_with_outputs_one_step_later(tmp_path):
    ssp = tmp_path / "arm"
    with zipfile.ZipFile(fmu_path("ArmControl.ssp")) as z:
        z.extractall(ssp)
    theirs_file, ours_file = tmp_path / "theirs.json", tmp_path / "ours.json"
    theirs_file.write_text(json.dumps(events(0.0)))
    ours_file.write_text(json.dumps(events(H)))
    theirs = libcosim_rows(ssp, H, STEPS, COLUMNS, scenario=theirs_file)
    ours = cosim_rows(ssp, H, STEPS, COLUMNS, scenario=ours_file)
    # The states and the controller's torque: to rounding (1e-12 of a column's largest
    # value, as without a scenario).
    for j in (0, 1, 3):
        scale = np.abs(theirs[:, j]).max()
        worst = np.abs(ours[:, j] - theirs[:, j]).max() / scale
        assert worst <= 1e-12, f"{COLUMNS[j]}: {worst:.3g}"
    # The disturbance column: ours one row earlier. Row j is the point j + 1.
    tau_d = theirs[:, 2], ours[:, 2]
    assert np.array_equal(tau_d[0][1:], tau_d[1][:-1])
    assert tau_d[1][48] == 0.0 and tau_d[1][49] == 50.0 and tau_d[1][119] == 0.0
    # The file unshifted is a different run: the comparison sees the output's timing.
    same_file = cosim_rows(ssp, H, STEPS, COLUMNS, scenario=theirs_file)
    assert np.abs(same_file[:, 0] - theirs[:, 0]).max() > 1e-7


def test_an_override_of_a_connected_input_is_libcosims_column_one_row_earlier(tmp_path):
    """A counter (x = t) feeding a sampler (y = u) at 1 s steps, the sampler's input
    overridden from 3 s to 6 s: whole numbers, compared exactly."""
    ssp = tmp_path / "pair"
    (ssp / "resources").mkdir(parents=True)
    for fmu in ("Dahlquist", "Feedthrough"):
        shutil.copy(fmu_path(f"test/{fmu}.fmu"), ssp / "resources" / f"{fmu}.fmu")
    (ssp / "SystemStructure.ssd").write_text(PAIR_SSD)
    scenario = tmp_path / "override.json"
    scenario.write_text(json.dumps({"events": [
        {"time": 3.0, "model": "sampler", "variable": "u", "action": "override",
         "value": 50.0},
        {"time": 6.0, "model": "sampler", "variable": "u", "action": "reset"},
    ], "end": 8.0}))
    columns = ["counter.x", "sampler.u", "sampler.y"]
    start = {"counter.lambda": 0.0, "counter.x0": 0.0, "counter.u": 1.0}
    theirs = libcosim_rows(ssp, 1.0, 10, columns, initial=start, scenario=scenario)
    ours = cosim_rows(ssp, 1.0, 10, columns, params=start, scenario=scenario)
    # Rows at t = 1, ..., 10. The override acts on the steps from 3, 4 and 5.
    assert ours[:, 1].tolist() == [1, 2, 50, 50, 50, 6, 7, 8, 9, 10]
    assert theirs[:, 1].tolist() == [0, 1, 2, 50, 50, 50, 6, 7, 8, 9]
    # The sampler's output and the counter: the same rows.
    assert np.array_equal(ours[:, [0, 2]], theirs[:, [0, 2]])
