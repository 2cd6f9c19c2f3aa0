"""The Python module's `loop_solver=`, `loop_tolerance=`, `max_loop_iterations=`,
`loop_relaxation=` and `real_time=` act as `cosim run`'s flags, and the loop keywords as
`cosim sweep`'s in `cosim.sweep`, in-process and on Dask workers (docs/semantics.md,
"Algebraic loops" and "Real time")."""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import fmu_path
from test_pymodule import (assert_frame_is_csv, assert_same_as_csv, cli_run, cli_sweep,
                           local_cluster)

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


# a.y = a.u / 2 + o, b.y = 2 - b.u / 2: the gain around the loop is -1/4, so fixed point
# converges, dividing the error by 4 a pass, and a.y = (1 + o) / 1.25. One fixed-point
# update leaves a quarter of the error (far above the default tolerance); relaxed by
# w = 1 / (1 + 1/4) = 0.8 it lands on the solution; Newton solves a linear loop in one.
CONTRACTING = {"a.k": 0.5, "b.k": -0.5, "b.offset": 2.0}
OFFSETS = [1.0, 3.0]
SOLVED = [(1.0 + o) / 1.25 for o in OFFSETS]
ONE_UPDATE = {"loop_solver": "fixed-point", "max_loop_iterations": 1}
ONE_UPDATE_FLAGS = ["--loop-solver", "fixed-point", "--max-loop-iterations", "1"]


def sweep_loop(loop, **keywords):
    return cosim.sweep(loop, stop=1.0, step=0.25, grid={"a.offset": OFFSETS},
                       params=CONTRACTING, metrics={"final": ["a.y"]}, threads=1, **keywords)


def assert_solved(frame):
    assert frame["error"].tolist() == ["", ""], frame["error"].tolist()
    # Within the bound the default tolerance gives a contraction of gain 1/4 (1e-10 scaled
    # by |x| < 4, times 4/3), with room.
    assert np.all(np.abs(frame["a.y.final"].to_numpy() - SOLVED) <= 1e-9), frame


def assert_every_run_stopped_after_one_update(caught):
    assert str(caught.value).startswith("every run failed; the first: at t = 0: algebraic "
                                        "loop "), caught.value
    for error in caught.value.result["error"]:
        assert "the fixed-point iteration" in error, error
        assert "after 1 iterations (--max-loop-iterations 1)" in error, error


def test_sweep_takes_the_loop_keywords_as_cosim_sweep_takes_its_flags(loop, tmp_path):
    # Newton, the default, and fixed point with the default 100 updates both solve it.
    assert_solved(sweep_loop(loop))
    assert_solved(sweep_loop(loop, loop_solver="fixed-point"))
    # With one update, fixed point stops every run (Newton would have solved it: the
    # solver reached the runs; the default 100 would have converged: so did the limit).
    with pytest.raises(cosim.Error) as caught:
        sweep_loop(loop, **ONE_UPDATE)
    assert_every_run_stopped_after_one_update(caught)
    # The relaxation that makes one update enough, and a tolerance one pass meets.
    relaxed = sweep_loop(loop, **ONE_UPDATE, loop_relaxation=0.8)
    assert_solved(relaxed)
    assert sweep_loop(loop, **ONE_UPDATE, loop_tolerance=10)["error"].tolist() == ["", ""]
    flags = ["--stop", "1", "--step", "0.25", "--grid", "a.offset=1,3", "--metric",
             "final=a.y", *[x for n, v in CONTRACTING.items() for x in ("--param", f"{n}={v}")]]
    assert_frame_is_csv(relaxed, cli_sweep(tmp_path, loop, flags + ONE_UPDATE_FLAGS +
                                           ["--loop-relaxation", "0.8"]))
    # Bad values, refused with the command line's words before any run.
    with pytest.raises(cosim.Error, match="kinsol"):
        sweep_loop(loop, loop_solver="kinsol")
    with pytest.raises(cosim.Error, match="--loop-tolerance 0"):
        sweep_loop(loop, loop_tolerance=0)
    with pytest.raises(cosim.Error, match="--max-loop-iterations 0"):
        sweep_loop(loop, max_loop_iterations=0)
    with pytest.raises(cosim.Error, match="--loop-relaxation 0"):
        sweep_loop(loop, loop_solver="fixed-point", loop_relaxation=0)


def test_the_loop_keywords_reach_a_sweeps_dask_workers(loop):
    from dask.distributed import Client

    with local_cluster() as cluster, Client(cluster) as client:
        client.wait_for_workers(2, timeout=60)
        with pytest.raises(cosim.Error) as caught:
            sweep_loop(loop, client=client, batch_size=1, **ONE_UPDATE)
        assert_every_run_stopped_after_one_update(caught)
        assert_solved(sweep_loop(loop, client=client, batch_size=1, **ONE_UPDATE,
                                 loop_relaxation=0.8))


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
