"""Scenarios against libcosim's scenario manager (libcosimpy, pinned in requirements.txt)
on the arm, run as libcosim runs it (`--algorithm jacobi --constant-step`).

What libcosim does differently, and these tests pin: it applies an action on an output to
the values it reads after the component's next step, so an output action (and its reset)
acts one base step later than ours; and its observer shows an input as it was before the
point's actions, one row later than our rows, which show the value the step from that point
uses. With the output events of our file one step later, the runs agree to rounding.
"""

from __future__ import annotations

import json
import zipfile

import numpy as np

from conftest import fmu_path
from test_libcosim_rates import cosim_rows, libcosim_rows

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
