"""The Python module's `loop_solver=`, `loop_tolerance=`, `max_loop_iterations=` and
`real_time=` act as `cosim run`'s flags (docs/semantics.md, "Algebraic loops" and "Real
time")."""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import fmu_path
from test_pymodule import assert_same_as_csv, cli_run

import cosim

SSD = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" version="1.0" name="Loop">
  <ssd:System name="Loop">
    <ssd:Elements>
      <ssd:Component name="a" type="application/x-fmu-sharedlibrary" source="resources/Feedthrough.fmu"/>
      <ssd:Component name="b" type="application/x-fmu-sharedlibrary" source="resources/Feedthrough.fmu"/>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="a" startConnector="y" endElement="b" endConnector="u"/>
      <ssd:Connection startElement="b" startConnector="y" endElement="a" endConnector="u"/>
    </ssd:Connections>
  </ssd:System>
</ssd:SystemStructureDescription>
"""

# a.y = 2 a.u + 1, b.y = 2 b.u + 1, wired in a loop: a.y = b.y = (2 + 1) / (1 - 4) = -1,
# which fixed point (gain 4 around the loop) cannot reach.
PARAMS = {"a.k": 2.0, "a.offset": 1.0, "b.k": 2.0, "b.offset": 1.0}


@pytest.fixture
def loop(tmp_path: Path) -> Path:
    system = tmp_path / "loop"
    (system / "resources").mkdir(parents=True)
    shutil.copy(fmu_path("test/Feedthrough.fmu"), system / "resources")
    (system / "SystemStructure.ssd").write_text(SSD)
    return system


def test_newton_solves_the_loop_as_the_command_line_does(loop, tmp_path):
    rows = cosim.run(loop, stop=1.0, step=0.25, params=PARAMS, loop_solver="newton")
    # Newton on a linear loop: exact up to rounding of the difference quotient.
    assert np.all(np.abs(rows["a.y"] + 1.0) <= 1e-9), rows["a.y"]
    flags = [x for name, value in PARAMS.items() for x in ("--param", f"{name}={value}")]
    out = cli_run(tmp_path, loop, "--stop", "1", "--step", "0.25", *flags)
    assert_same_as_csv(rows, out)


def test_a_loop_fixed_point_cannot_solve_raises_naming_it(loop):
    with pytest.raises(cosim.Error) as caught:
        cosim.run(loop, stop=1.0, step=0.25, params=PARAMS, loop_solver="fixed-point",
                  max_loop_iterations=10)
    message = str(caught.value)
    assert "algebraic loop" in message and "a.y" in message and "b.u" in message, message
    assert "--max-loop-iterations 10" in message, message
    with pytest.raises(cosim.Error, match="kinsol"):
        cosim.run(loop, stop=1.0, params=PARAMS, loop_solver="kinsol")
    with pytest.raises(cosim.Error, match="loop-relaxation 0"):
        cosim.run(loop, stop=1.0, params=PARAMS, loop_solver="fixed-point", loop_relaxation=0)
    with pytest.raises(cosim.Error, match="loop-tolerance 0"):
        cosim.run(loop, stop=1.0, params=PARAMS, loop_tolerance=0)


def test_real_time_paces_the_run_and_reports_the_factor(tmp_path):
    dahlquist = fmu_path("test/Dahlquist.fmu")
    stats = tmp_path / "s.json"
    began = time.perf_counter()
    cosim.run(dahlquist, stop=1.0, step=0.01, real_time=4, stats=stats)
    wall = time.perf_counter() - began
    # A quarter of a second at least (rows are never early; 5% for the clock's rounding),
    # and at most 3 s more than that on a loaded machine.
    assert 0.95 * 0.25 <= wall <= 0.25 + 3.0, wall
    achieved = json.loads(stats.read_text())["real_time_factor"]
    assert 1.0 / 3.25 <= achieved <= 4.0 * 1.0001, achieved
    cosim.run(dahlquist, stop=1.0, step=0.01, stats=stats)
    assert "real_time_factor" not in json.loads(stats.read_text())
