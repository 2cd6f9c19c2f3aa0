"""The Python module `cosim` (python/) against the `cosim` command line it fronts.

- `cosim.run` gives the values of `cosim run`'s CSV bit for bit (fig4..fig7 of ArmControl.ssp,
  a single FMU, the arm as Model Exchange with both solvers), and `params`, `input`, `variables` and `output_interval` do what the flags
  `--param`, `--input`, `--variables` and `--output-interval` do.
- A simulation leaves the GIL: Python code keeps running beside two simulations running in
  two threads, and their results are those of the same runs one after the other.
- `cosim.sweep` gives `cosim sweep`'s CSV bit for bit, in-process and on a Dask LocalCluster
  of 2 worker processes (loopback only), where each worker loads the system once, and where a
  worker killed in the middle of the sweep still leaves the complete, equal result.
- Failures raise `cosim.Error` with the command line's one-line message, in a child Python that
  does not crash, and leave no temporary directory behind; an FMU that ends the run early warns
  as the command line does; Ctrl-C stops a run and an in-process sweep.
- README's example runs as written.

The module is the one `cargo xtask test` installs into the project's venv (`pip install
./python`, xtask/src/python.rs).
"""

from __future__ import annotations

import csv
import gc
import json
import logging
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from binaries import cosim_binary
from conftest import ROOT, fmu_path

try:
    import cosim
except ImportError as e:  # pragma: no cover - a setup problem, said in one line
    raise ImportError(
        f"the Python module cosim is not installed ({e}): run `cargo xtask test`, or "
        "`pip install ./python` in the venv") from e

FIGURES = ("fig4", "fig5", "fig6", "fig7")


@pytest.fixture(scope="module")
def ssp() -> Path:
    return fmu_path("ArmControl.ssp")


def cli(*args, check=True, env=None):
    done = subprocess.run([str(cosim_binary()), *map(str, args)], capture_output=True,
                          text=True, env=env)
    if check and done.returncode != 0:
        raise AssertionError(f"cosim {' '.join(map(str, args))} failed: {done.stderr.strip()}")
    return done


def cli_error(*args) -> str:
    """The one-line message of a command that must fail, without its `error: `."""
    done = cli(*args, check=False)
    assert done.returncode != 0, f"cosim {' '.join(map(str, args))} succeeded"
    lines = done.stderr.strip().splitlines()
    assert lines and lines[-1].startswith("error: "), done.stderr
    return lines[-1][len("error: "):]


def read_csv(path: Path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


def same_doubles(got, texts, what):
    """`got` (float64) holds exactly the doubles the texts read back as (NaN as NaN)."""
    want = np.array([float(t) if t != "" else np.nan for t in texts], dtype=np.float64)
    got = np.asarray(got, dtype=np.float64)
    assert got.shape == want.shape, what
    nan = np.isnan(want)
    assert np.array_equal(np.isnan(got), nan), f"{what}: NaN at other rows"
    bad = np.flatnonzero(got[~nan].view(np.uint64) != want[~nan].view(np.uint64))
    assert bad.size == 0, (f"{what}: {bad.size} values differ, the first at row "
                           f"{np.flatnonzero(~nan)[bad[0]]}: {got[~nan][bad[0]]!r} against "
                           f"{want[~nan][bad[0]]!r}")


def assert_same_as_csv(array, path: Path):
    """The structured array holds the CSV's columns, in order, and its values bit for bit."""
    header, rows = read_csv(path)
    assert list(array.dtype.names) == header
    assert len(array) == len(rows) > 0
    columns = list(zip(*rows))
    for name, texts in zip(header, columns):
        field = array[name]
        if field.dtype.kind == "f":
            same_doubles(field, texts, name)
        elif field.dtype.kind == "i":
            assert field.tolist() == [int(t) for t in texts], name
        elif field.dtype.kind == "b":
            assert set(texts) <= {"0", "1"}, name
            assert field.tolist() == [t == "1" for t in texts], name
        else:
            raise AssertionError(f"{name}: unexpected dtype {field.dtype}")


def cli_run(tmp_path: Path, system, *flags) -> Path:
    out = tmp_path / f"cli-{len(list(tmp_path.iterdir()))}.csv"
    cli("run", system, *flags, "--out", out)
    return out


# ---------------------------------------------------------------------------------- run


@pytest.mark.parametrize("figure", FIGURES)
def test_run_equals_the_command_line_on_every_parameter_set(ssp, tmp_path, figure):
    result = cosim.run(ssp, parameter_set=figure)
    assert result.dtype.names[0] == "time" and "controller.tau1" in result.dtype.names
    assert result["time"][-1] == 10.0 and len(result) == 10001
    assert_same_as_csv(result, cli_run(tmp_path, ssp, "--parameter-set", figure))


def test_run_equals_the_command_line_with_jacobi_and_explicit_times(ssp, tmp_path):
    result = cosim.run(str(ssp), stop=2.5, step=0.002, start=0.5, parameter_set="fig6",
                       algorithm="jacobi")
    # The contract's order of the arguments.
    assert np.array_equal(result, cosim.run(ssp, 2.5, 0.002, 0.5, "fig6", None, "jacobi"))
    assert result["time"][0] == 0.5 and result["time"][-1] == 2.5
    assert_same_as_csv(result, cli_run(tmp_path, ssp, "--stop", "2.5", "--step", "0.002",
                                       "--start", "0.5", "--parameter-set", "fig6",
                                       "--algorithm", "jacobi"))
    # Not the Gauss-Seidel run: the algorithm is passed on.
    gauss = cosim.run(ssp, stop=2.5, step=0.002, start=0.5, parameter_set="fig6")
    assert not np.array_equal(gauss["controller.tau1"], result["controller.tau1"])


def test_run_equals_the_command_line_on_a_single_fmu(plant_fmu, tmp_path):
    result = cosim.run(plant_fmu, stop=3.0)
    assert result.dtype.names == ("time", "q1", "q2", "dq1", "dq2", "x", "y")
    assert_same_as_csv(result, cli_run(tmp_path, plant_fmu, "--stop", "3"))


@pytest.mark.parametrize("solver", ["cvode", "euler"])
def test_run_equals_the_command_line_as_model_exchange(plant_fmu, tmp_path, solver):
    # The arm is a Model Exchange FMU as well: interface_type= and solver= are the flags.
    result = cosim.run(plant_fmu, stop=0.5, interface_type="me", solver=solver)
    assert_same_as_csv(result, cli_run(tmp_path, plant_fmu, "--stop", "0.5",
                                       "--interface-type", "me", "--solver", solver))
    with pytest.raises(cosim.Error, match="unknown interface type `xx`"):
        cosim.run(plant_fmu, stop=0.5, interface_type="xx")


def test_integer_columns_keep_their_type(controller_fmu, tmp_path):
    variables = ["variant", "tau1", "k1"]
    result = cosim.run(controller_fmu, stop=0.5, variables=variables,
                       params={"variant": 3})
    assert result.dtype["variant"] == np.int32
    assert set(result["variant"]) == {3}
    assert_same_as_csv(result, cli_run(tmp_path, controller_fmu, "--stop", "0.5",
                                       "--variables", ",".join(variables),
                                       "--param", "variant=3"))


REFERENCE = ROOT.parent / "shared" / "fmus" / "reference-fmus" / "2.0" / "Feedthrough.fmu"


def test_every_column_type_and_an_input_array_of_every_type(tmp_path):
    """The Reference FMU Feedthrough (beside the checkout) echoes an input of each type:
    Integer and Enumeration columns come back as int32, Booleans as bool, as the CSV says."""
    if not REFERENCE.exists():
        message = f"{REFERENCE.name} of the Reference FMUs is not beside the checkout"
        if os.environ.get("CI") == "true":
            pytest.fail(message + "; under CI=true it is required")
        pytest.skip(message)
    t = np.array([0.0, 0.5, 0.5, 1.2, 2.0])
    array = np.array(list(zip(t, [0.25, 1.0, -2.5, 3.0, 0.0], [-3, 4, 4, 7, 0],
                              [False, True, False, True, True], [1, 2, 2, 1, 2])),
                     dtype=[("time", np.float64), ("Float64_continuous_input", np.float64),
                            ("Int32_input", np.int32), ("Boolean_input", np.bool_),
                            ("Enumeration_input", np.int64)])
    path = tmp_path / "input.csv"
    path.write_text("time,Float64_continuous_input,Int32_input,Boolean_input,Enumeration_input\n"
                    "0.0,0.25,-3,0,1\n0.5,1.0,4,1,2\n0.5,-2.5,4,0,2\n1.2,3.0,7,1,1\n"
                    "2.0,0.0,0,1,2\n")
    result = cosim.run(REFERENCE, stop=2.0, step=0.1, input=array)
    assert result.dtype["Int32_output"] == np.int32
    assert result.dtype["Boolean_output"] == np.bool_
    assert result.dtype["Enumeration_output"] == np.int32
    assert result["Boolean_output"].any() and not result[
        "Boolean_output"].all()
    assert_same_as_csv(result, cli_run(tmp_path, REFERENCE, "--stop", "2", "--step", "0.1",
                                       "--input", path))


def test_params_act_as_the_param_flag(ssp, tmp_path):
    params = {"controller.k1": 20.0, "plant.m2": 2.75, "controller.variant": 2}
    result = cosim.run(ssp, stop=2.0, parameter_set="fig5", params=params)
    assert_same_as_csv(result, cli_run(tmp_path, ssp, "--stop", "2", "--parameter-set", "fig5",
                                       "--param", "controller.k1=20.0",
                                       "--param", "plant.m2=2.75",
                                       "--param", "controller.variant=2"))
    plain = cosim.run(ssp, stop=2.0, parameter_set="fig5")
    assert not np.array_equal(plain["plant.q1"], result["plant.q1"])
    # The value goes through as the double given: the shortest text that reads back as it.
    odd = 0.1 + 0.2
    assert np.array_equal(
        cosim.run(ssp, stop=1.0, params={"plant.m2": odd})["plant.q1"],
        cosim.run(ssp, stop=1.0, params={"plant.m2": np.float64(odd)})["plant.q1"])
    assert_same_as_csv(cosim.run(ssp, stop=1.0, params={"plant.m2": odd}),
                       cli_run(tmp_path, ssp, "--stop", "1", "--param",
                               f"plant.m2={odd!r}"))


def test_variables_act_as_the_variables_flag(ssp, tmp_path):
    wanted = ["plant.q*", "controller.err1", "controller.k?"]
    result = cosim.run(ssp, stop=1.0, variables=wanted)
    assert result.dtype.names[:5] == ("time", "plant.q1", "plant.q2", "plant.q1_0", "plant.q2_0")
    assert "controller.k1" in result.dtype.names and "controller.tau1" not in result.dtype.names
    assert_same_as_csv(result, cli_run(tmp_path, ssp, "--stop", "1",
                                       "--variables", ",".join(wanted)))
    # The flag's comma-separated text too.
    assert np.array_equal(result, cosim.run(ssp, stop=1.0, variables=",".join(wanted)))


def test_output_interval_acts_as_the_flag(ssp, tmp_path):
    result = cosim.run(ssp, stop=1.0, step=0.001, output_interval=0.05)
    assert len(result) == 21 and result["time"][1] == 0.05
    assert_same_as_csv(result, cli_run(tmp_path, ssp, "--stop", "1", "--step", "0.001",
                                       "--output-interval", "0.05"))
    # Its rows are those of the full run at the same times, bit for bit.
    full = cosim.run(ssp, stop=1.0, step=0.001)
    assert np.array_equal(full[::50], result)


def test_step_of_acts_as_the_flag(ssp, tmp_path):
    """A controller stepping every 4 base steps: the command line's rows bit for bit, its
    torque held between its own steps, and the refusals the command line makes."""
    result = cosim.run(ssp, stop=0.2, step=0.001, step_of={"controller": 0.004})
    assert_same_as_csv(result, cli_run(tmp_path, ssp, "--stop", "0.2", "--step", "0.001",
                                       "--step-of", "controller=0.004"))
    tau = result["controller.tau1"]
    for k in range(len(tau) - 1):
        assert tau[k] == tau[k - k % 4], f"row {k} is not the value of row {k - k % 4}"
    assert len(set(tau[::4].tolist())) > 1
    assert not np.array_equal(result, cosim.run(ssp, stop=0.2, step=0.001))
    for step_of, flag in (({"controller": 0.0025}, "controller=0.0025"),
                          ({"nobody": 0.002}, "nobody=0.002")):
        with pytest.raises(cosim.Error) as e:
            cosim.run(ssp, stop=0.2, step=0.001, step_of=step_of)
        assert str(e.value) == cli_error("run", ssp, "--stop", "0.2", "--step", "0.001",
                                         "--step-of", flag, "--out", tmp_path / "no.csv")
    assert not (tmp_path / "no.csv").exists()
    with pytest.raises(cosim.Error, match="step_of: expected a dict"):
        cosim.run(ssp, stop=0.2, step_of=[("controller", 0.004)])


def test_sweep_takes_step_of(ssp, tmp_path):
    grid = {"controller.k1": [10.0, 20.0]}
    frame = cosim.sweep(ssp, stop=0.5, step=0.001, grid=grid, threads=1,
                        step_of={"controller": 0.002})
    assert_frame_is_csv(frame, cli_sweep(tmp_path, ssp, [
        "--stop", "0.5", "--step", "0.001", "--grid", "controller.k1=10,20",
        "--step-of", "controller=0.002"]))
    assert not frame.equals(cosim.sweep(ssp, stop=0.5, step=0.001, grid=grid, threads=1))


def test_sweep_takes_a_scenario(ssp, tmp_path):
    scenario = tmp_path / "step.yml"
    scenario.write_text("events:\n  - {time: 0.2, model: plant, variable: tau_d1, "
                        "action: override, value: 50}\n")
    grid = {"controller.k1": [10.0, 20.0]}
    frame = cosim.sweep(ssp, stop=0.5, step=0.001, grid=grid, threads=1, scenario=scenario)
    assert_frame_is_csv(frame, cli_sweep(tmp_path, ssp, [
        "--stop", "0.5", "--step", "0.001", "--grid", "controller.k1=10,20",
        "--scenario", scenario]))
    assert not frame.equals(cosim.sweep(ssp, stop=0.5, step=0.001, grid=grid, threads=1))


def test_scenario_acts_as_the_flag(ssp, tmp_path):
    """A disturbance stepped at 0.1 s: the command line's rows bit for bit, the step from
    its row on and not before, and a bad file refused with the command line's message."""
    scenario = tmp_path / "step.yml"
    scenario.write_text("events:\n  - {time: 0.1, model: plant, variable: tau_d1, "
                        "action: override, value: 50}\n")
    flags = ("--stop", "0.2", "--step", "0.001", "--variables", "plant.q1,plant.tau_d1")
    result = cosim.run(ssp, stop=0.2, step=0.001, variables=["plant.q1", "plant.tau_d1"],
                       scenario=scenario)
    assert_same_as_csv(result, cli_run(tmp_path, ssp, *flags, "--scenario", scenario))
    plain = cosim.run(ssp, stop=0.2, step=0.001, variables=["plant.q1", "plant.tau_d1"])
    assert np.array_equal(result[:100], plain[:100])
    assert (result["plant.tau_d1"][100:] == 50.0).all()
    assert result["plant.q1"][101] != plain["plant.q1"][101]
    scenario.write_text("events:\n  - {time: 0.1, model: plant, variable: nope, "
                        "action: reset}\n")
    with pytest.raises(cosim.Error) as e:
        cosim.run(ssp, stop=0.2, step=0.001, scenario=scenario)
    assert str(e.value) == cli_error("run", ssp, *flags, "--scenario", scenario,
                                     "--out", tmp_path / "no.csv")
    assert "event 1 (time 0.1)" in str(e.value)


def plant_input():
    t = np.linspace(0.0, 2.0, 41)
    return np.array(list(zip(t, 30.0 + 5.0 * np.sin(3 * t), 5.0 * np.cos(t), 0.1 * t / 3)),
                    dtype=[("time", np.float64), ("tau1", np.float64), ("tau2", np.float64),
                           ("tau_d1", np.float64)])


def test_input_acts_as_the_input_flag_as_a_file_and_as_an_array(plant_fmu, tmp_path):
    array = plant_input()
    path = tmp_path / "input.csv"
    with open(path, "w") as f:
        f.write("time,tau1,tau2,tau_d1\n")
        for row in array:
            f.write(",".join(repr(float(v)) for v in row) + "\n")
    from_file = cosim.run(plant_fmu, stop=2.0, step=0.01, input=path)
    from_array = cosim.run(plant_fmu, stop=2.0, step=0.01, input=array)
    cli_out = cli_run(tmp_path, plant_fmu, "--stop", "2", "--step", "0.01", "--input", path)
    assert_same_as_csv(from_file, cli_out)
    assert_same_as_csv(from_array, cli_out)
    # The input drives the plant: without it the run is another.
    assert not np.array_equal(cosim.run(plant_fmu, stop=2.0, step=0.01)["q1"],
                              from_file["q1"])


def test_info_describes_the_system(ssp):
    described = cosim.info(ssp)
    assert described["kind"] == "ssp"
    assert sorted(described["parameter_sets"]) == list(FIGURES)
    assert {c["name"] for c in described["components"]} == {"plant", "controller"}
    assert {"from": "plant.q1", "to": "controller.q1"} in described["connections"]
    assert {"from": "controller.tau1", "to": "plant.tau1"} in described["connections"]


def test_info_speaks_each_fmi_versions_own_words():
    """The FMI 3.0 plant's variables are Float64 with 3.0's value references and interfaces;
    the FMI 2.0 plant's the same variables are Real."""
    three = cosim.info(fmu_path("fmi3/TwoLinkArm.fmu"))["components"][0]
    two = cosim.info(fmu_path("TwoLinkArm.fmu"))["components"][0]
    assert three["fmi_version"] == "3.0" and two["fmi_version"] == "2.0"
    assert three["interfaces"] == ["CoSimulation", "ModelExchange"]
    by_name3 = {v["name"]: v for v in three["variables"]}
    by_name2 = {v["name"]: v for v in two["variables"]}
    assert by_name3["tau1"]["type"] == "Float64" and by_name2["tau1"]["type"] == "Real"
    assert by_name3["time"]["causality"] == "independent"
    assert by_name3["tau1"]["causality"] == "input" and by_name3["tau1"]["dimensions"] == []
    # Value references are the FMU's own, not positions in a 2.0 view.
    xml = subprocess.run(["unzip", "-p", str(fmu_path("fmi3/TwoLinkArm.fmu")),
                          "modelDescription.xml"], capture_output=True, text=True).stdout
    assert f'name="tau1" valueReference="{by_name3["tau1"]["value_reference"]}"' in xml


# ---------------------------------------------------------------------------------- GIL


def test_the_gil_is_released_while_simulations_run(ssp):
    """Two simulations run in two threads while this thread ticks: with the GIL held by a
    run, no tick could happen while it runs (a gap as long as a whole run)."""
    kwargs = [dict(stop=1000.0, parameter_set=f, output_interval=1.0) for f in ("fig4", "fig7")]
    alone = [cosim.run(ssp, **k) for k in kwargs]
    spans, results = [None, None], [None, None]
    go = threading.Barrier(3)

    def simulate(i):
        go.wait()
        t0 = time.perf_counter()
        results[i] = cosim.run(ssp, **kwargs[i])
        spans[i] = (t0, time.perf_counter())

    threads = [threading.Thread(target=simulate, args=(i,)) for i in range(2)]
    for t in threads:
        t.start()
    go.wait()
    ticks = [time.perf_counter()]
    while any(t.is_alive() for t in threads):
        time.sleep(0.001)
        ticks.append(time.perf_counter())
    for t in threads:
        t.join()
    # Each thread got its own run's result, as run alone.
    for got, want in zip(results, alone):
        assert np.array_equal(got, want)
    (a0, a1), (b0, b1) = spans
    shortest = min(a1 - a0, b1 - b0)
    assert shortest > 0.3, f"the runs are too short ({shortest:.3f} s) to tell"
    # The two runs overlap in time ...
    assert max(a0, b0) < min(a1, b1)
    # ... and this thread kept running all along (a gap of a whole run if a run held the GIL).
    during = [t for t in ticks if max(a0, b0) <= t <= min(a1, b1)]
    gaps = np.diff(ticks)
    assert len(during) > 10 and gaps.max() < 0.5 * shortest, (
        f"longest pause of the ticking thread {gaps.max():.3f} s against runs of "
        f"{shortest:.3f} s")


# ---------------------------------------------------------------------------------- sweeps

SWEEP = dict(stop=3.0, parameter_set="fig6", grid={"controller.k1": "10:40:3",
                                                   "controller.lambda": [15.0, 30.0]},
             random={"plant.m2": (1.0, 3.0)}, samples=3, seed=7)
SWEEP_FLAGS = ["--stop", "3", "--parameter-set", "fig6", "--grid", "controller.k1=10:40:3",
               "--grid", "controller.lambda=15,30", "--random", "plant.m2=1..3",
               "--samples", "3", "--seed", "7"]
# A sweep where some runs fail: Faulty fails at its fault_time, here before the stop time.
FAULTY_SWEEP = dict(stop=1.0, grid={"Faulty.fault_time": [0.25, 2.0, 0.5, 3.0]},
                    metrics={"torque": ["Faulty.y"], "error": ["Faulty.y"], "rms_from": 0.5})
FAULTY_FLAGS = ["--stop", "1", "--grid", "Faulty.fault_time=0.25,2,0.5,3", "--torque", "Faulty.y",
                "--error", "Faulty.y", "--rms-from", "0.5"]


def test_extrapolation_acts_as_the_flag_in_run_and_sweep(ssp, tmp_path):
    flags = ["--parameter-set", "fig5", "--stop", "2", "--step", "0.004"]
    for order in (1, 2):
        result = cosim.run(ssp, stop=2, step=0.004, parameter_set="fig5", extrapolation=order)
        assert_same_as_csv(result, cli_run(tmp_path, ssp, *flags, "--extrapolation", order))
    held = cosim.run(ssp, stop=2, step=0.004, parameter_set="fig5")
    assert not np.array_equal(held, result), "extrapolation changed nothing"
    grid = {"controller.lambda": [0.0, 40.0]}
    frame = cosim.sweep(ssp, stop=2, step=0.004, grid=grid, parameter_set="fig5", threads=2,
                        extrapolation=1)
    assert_frame_is_csv(frame, cli_sweep(tmp_path, ssp, [*flags, "--extrapolation", "1",
                                                         "--grid", "controller.lambda=0,40"]))
    with pytest.raises(cosim.Error, match=r"must be 0 \(hold\), 1 \(linear\) or 2"):
        cosim.run(ssp, stop=1, extrapolation=3)


def test_adaptive_acts_as_the_flag_in_run_and_sweep(ssp, tmp_path):
    flags = ["--parameter-set", "fig6", "--stop", "1", "--step", "0.01",
             "--output-interval", "0.05"]
    result = cosim.run(ssp, stop=1, step=0.01, parameter_set="fig6", output_interval=0.05,
                       adaptive=1e-6, atol=1e-7, extrapolation=1, stats=tmp_path / "py.json")
    cli_stats = tmp_path / "cli.json"
    csv = cli_run(tmp_path, ssp, *flags, "--adaptive", "1e-6", "--atol", "1e-7",
                  "--extrapolation", "1", "--stats", cli_stats)
    assert_same_as_csv(result, csv)
    # Rows at t0 + k h for every fifth k, as a fixed-step run writes them.
    assert result["time"].tolist() == [5 * j * 0.01 for j in range(21)]
    ours, theirs = (json.loads(p.read_text()) for p in (tmp_path / "py.json", cli_stats))
    assert list(ours) == ["steps", "rejected", "do_step_calls", "min_step", "max_step",
                          "wall_s"]
    for key in ("steps", "rejected", "do_step_calls", "min_step", "max_step"):
        assert ours[key] == theirs[key], key
    assert ours["rejected"] > 0 and ours["min_step"] < ours["max_step"]
    grid = {"controller.lambda": [0.0, 40.0]}
    frame = cosim.sweep(ssp, stop=1, step=0.01, grid=grid, parameter_set="fig6", threads=2,
                        adaptive=1e-6, max_step=2e-3)
    sweep_flags = ["--parameter-set", "fig6", "--stop", "1", "--step", "0.01"]
    assert_frame_is_csv(frame, cli_sweep(tmp_path, ssp, [*sweep_flags, "--adaptive", "1e-6",
                                                         "--max-step", "2e-3", "--grid",
                                                         "controller.lambda=0,40"]))
    fixed = cosim.sweep(ssp, stop=1, step=0.01, grid=grid, parameter_set="fig6", threads=2)
    assert not frame.equals(fixed), "the adaptive step changed nothing"
    with pytest.raises(cosim.Error, match=r"--adaptive -1: must be a positive number"):
        cosim.run(ssp, stop=1, adaptive=-1)
    with pytest.raises(cosim.Error, match=r"--max-step"):
        cosim.sweep(ssp, stop=1, step=0.01, grid=grid, adaptive=1e-6, min_step=1e-3,
                    max_step=1e-4)


def test_isolate_compat_constant_step_and_nan_act_as_the_flags(ssp, rogue, tmp_path):
    base = ["--parameter-set", "fig6", "--stop", "0.5", "--step", "0.001"]
    for keywords, flags in [
        ({"isolate": True}, ["--isolate"]),
        ({"isolate": True, "call_timeout": 5}, ["--isolate", "--call-timeout", "5"]),
        ({"compat": "fmpy"}, ["--compat", "fmpy"]),
        ({"constant_step": True}, ["--constant-step"]),
    ]:
        result = cosim.run(ssp, stop=0.5, step=0.001, parameter_set="fig6", **keywords)
        assert_same_as_csv(result, cli_run(tmp_path, ssp, *base, *flags))
    # Isolated, the same doubles as in process.
    alone = cosim.run(ssp, stop=0.5, step=0.001, parameter_set="fig6")
    isolated = cosim.run(ssp, stop=0.5, step=0.001, parameter_set="fig6", isolate=True)
    assert alone.tobytes() == isolated.tobytes()
    # Rogue mode 2 leaves y = NaN from its fault time 0.5 on.
    kept = cosim.run(rogue, params={"mode": 2}, nan="continue")
    assert_same_as_csv(kept, cli_run(tmp_path, rogue, "--param", "mode=2", "--nan",
                                     "continue"))
    assert np.isnan(kept["y"][-1]) and not np.isnan(kept["y"][0])
    for keywords, match in [
        ({"compat": "libcosim"}, "invalid value 'libcosim' for compat"),
        ({"nan": "ignore"}, "invalid value 'ignore' for nan"),
        ({"call_timeout": 1}, "call_timeout needs isolate=True"),
        ({"isolate": True, "call_timeout": 0}, "--call-timeout must be a positive number"),
    ]:
        with pytest.raises(cosim.Error, match=match):
            cosim.run(ssp, stop=0.5, **keywords)


def cli_sweep(tmp_path: Path, system, flags) -> Path:
    out = tmp_path / f"sweep-{len(list(tmp_path.iterdir()))}.csv"
    cli("sweep", system, *flags, "--threads", "2", "--quiet", "--out", out)
    return out


def assert_frame_is_csv(frame, path: Path):
    """The DataFrame holds the sweep CSV's rows and columns, every number bit for bit."""
    header, rows = read_csv(path)
    assert list(frame.columns) == header
    assert len(frame) == len(rows) > 0
    columns = list(zip(*rows))
    assert frame["run"].tolist() == [int(t) for t in columns[0]]
    for name, texts in zip(header[1:-1], columns[1:-1]):
        assert frame[name].dtype == np.float64, name
        same_doubles(frame[name].to_numpy(), texts, name)
    assert frame["error"].tolist() == list(columns[-1])


@pytest.fixture(scope="module")
def faulty():
    return fmu_path("test/Faulty.fmu")


@pytest.fixture(scope="module")
def rogue():
    return fmu_path("test/Rogue.fmu")


def test_a_sweeps_tolerance_reaches_the_fmus_as_the_flag_does(rogue, tmp_path):
    """`tolerance` is the FMUs' relative tolerance in `cosim.sweep` as in `cosim.run` (Rogue
    reports the tolerance fmi2SetupExperiment got, 0 for none); the settling band is
    `metrics["settling_band"]`."""
    metrics = {"torque": ["tolerance"], "error": ["y"], "settling_band": 0.5}
    grid = {"fault_time": [0.5, 0.6]}
    kept = cosim.sweep(rogue, stop=0.2, step=0.1, grid=grid, metrics=metrics, threads=1)
    assert kept["tolerance.peak_abs"].tolist() == [0.0, 0.0]
    given = cosim.sweep(rogue, stop=0.2, step=0.1, grid=grid, metrics=metrics, threads=1,
                        tolerance=1e-4)
    assert given["tolerance.peak_abs"].tolist() == [1e-4, 1e-4]
    assert_frame_is_csv(given, cli_sweep(tmp_path, rogue, [
        "--stop", "0.2", "--step", "0.1", "--grid", "fault_time=0.5,0.6",
        "--torque", "tolerance", "--error", "y", "--settling-band", "0.5",
        "--tolerance", "1e-4"]))
    run = cosim.run(rogue, stop=0.2, step=0.1, variables=["tolerance"], tolerance=1e-4)
    assert run["tolerance"].tolist() == [1e-4] * 3


def test_sweep_in_process_equals_cosim_sweep(ssp, faulty, tmp_path):
    frame = cosim.sweep(ssp, threads=2, **SWEEP)
    assert len(frame) == 3 * 2 * 3 and frame["error"].eq("").all()
    assert_frame_is_csv(frame, cli_sweep(tmp_path, ssp, SWEEP_FLAGS))
    # The contract's order of the arguments.
    s = SWEEP
    assert frame.equals(cosim.sweep(ssp, s["stop"], None, s["grid"], s["random"], s["samples"],
                                    s["seed"], None, s["parameter_set"], None))
    frame = cosim.sweep(faulty, **FAULTY_SWEEP)
    failed = frame["error"] != ""
    assert failed.tolist() == [True, False, True, False]
    assert frame["error"][0].startswith("at t = 0.25: Faulty: fmi2DoStep returned fmi2Error")
    assert frame.loc[failed, "Faulty.y.peak_abs"].isna().all()
    assert_frame_is_csv(frame, cli_sweep(tmp_path, faulty, FAULTY_FLAGS))


def local_cluster(**kwargs):
    from dask.distributed import LocalCluster

    # Loopback only, two worker processes of one thread each; no dashboard.
    return LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                        host="127.0.0.1", dashboard_address=None, scheduler_port=0,
                        silence_logs=logging.ERROR, **kwargs)


def worker_loads(client):
    def loads():
        import cosim._dask

        return cosim._dask.loads

    return client.run(loads)


def test_sweep_on_dask_equals_cosim_sweep(ssp, faulty, tmp_path, monkeypatch):
    """On 2 worker processes, with a TMPDIR of their own: the command line's rows, each worker
    loading the system once, and nothing of ours left in TMPDIR once the cluster is closed."""
    from dask.distributed import Client

    private = tmp_path / "tmp"
    private.mkdir()
    monkeypatch.setenv("TMPDIR", str(private))
    with local_cluster() as cluster, Client(cluster) as client:
        client.wait_for_workers(2, timeout=60)
        before = worker_loads(client)
        addresses = sorted(before)
        assert len(addresses) == 2
        assert all(a.startswith("tcp://127.0.0.1:") for a in addresses)
        # A path relative to the caller's directory, which is not the workers'.
        with monkeypatch.context() as m:
            m.chdir(ssp.parent)
            frame = cosim.sweep(ssp.name, client=client, batch_size=2, **SWEEP)
        assert_frame_is_csv(frame, cli_sweep(tmp_path, ssp, SWEEP_FLAGS))
        # Nine tasks over two workers: both took some, and each loaded the system once.
        after = worker_loads(client)
        assert sorted(after) == addresses
        assert [after[a] - before[a] for a in addresses] == [1, 1]
        # Where the workers keep it unpacked meanwhile.
        held = [n for n in os.listdir(private) if n.startswith("cosim-ssp-")]
        assert len(held) == 2, held
        # The FMI 3.0 system sweeps to the same rows, bit for bit, on the workers and here.
        fmi3 = ssp.parent / "fmi3" / ssp.name
        assert cosim.sweep(fmi3, client=client, batch_size=2, **SWEEP).equals(frame)
        assert cosim.sweep(fmi3, threads=2, **SWEEP).equals(frame)
        # A sweep with failing runs: their rows hold the command line's messages.
        frame = cosim.sweep(faulty, client=client, batch_size=1, **FAULTY_SWEEP)
        assert (frame["error"] != "").tolist() == [True, False, True, False]
        assert_frame_is_csv(frame, cli_sweep(tmp_path, faulty, FAULTY_FLAGS))
    gc.collect()
    assert [n for n in os.listdir(private) if n.startswith("cosim-")] == []


def test_sweep_on_dask_survives_a_killed_worker(ssp, tmp_path, monkeypatch):
    """A worker plugin kills its own worker process (SIGKILL, no goodbye) once it has
    finished two of the sweep's tasks; Dask runs the lost tasks again on the other worker
    (and on the one the nanny starts in its place), and the result is complete and equal."""
    from dask.distributed import Client, WorkerPlugin

    marker = tmp_path / "killed"
    # The killed worker cannot remove its unpacked system: it stays here, not in the
    # system's temporary directory.
    (tmp_path / "tmp").mkdir()
    monkeypatch.setenv("TMPDIR", str(tmp_path / "tmp"))

    class KillOnce(WorkerPlugin):
        def __init__(self, marker):
            self.marker = str(marker)
            self.finished = 0

        def transition(self, key, start, finish, **kwargs):
            if not (isinstance(key, str) and key.startswith("cosim-sweep-")
                    and finish == "memory"):
                return
            self.finished += 1
            if self.finished < 2:
                return
            try:
                fd = os.open(self.marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
            except FileExistsError:
                return
            os.write(fd, f"{os.getpid()} {self.finished}".encode())
            os.close(fd)
            os.kill(os.getpid(), signal.SIGKILL)

    flags = ["--stop", "2", "--parameter-set", "fig4", "--grid", "controller.k1=10:40:8",
             "--random", "plant.m2=1..3", "--samples", "4", "--seed", "11"]
    with local_cluster() as cluster, Client(cluster) as client:
        client.wait_for_workers(2, timeout=60)
        pids = set(client.run(os.getpid).values())
        client.register_plugin(KillOnce(marker))
        frame = cosim.sweep(ssp, stop=2.0, parameter_set="fig4",
                            grid={"controller.k1": "10:40:8"}, random={"plant.m2": (1, 3)},
                            samples=4, seed=11, client=client, batch_size=2)
        assert marker.exists(), "no worker was killed"
        pid, finished = map(int, marker.read_text().split())
        assert pid in pids and finished == 2
        # The killed worker is gone for good (once its nanny has reaped it).
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                break
            time.sleep(0.05)
        else:
            raise AssertionError(f"the killed worker {pid} is still there")
    # 32 runs in 16 tasks: the kill came in the middle, and no run is missing.
    assert len(frame) == 32 and frame["error"].eq("").all()
    assert_frame_is_csv(frame, cli_sweep(tmp_path, ssp, flags))


# ---------------------------------------------------------------------------------- errors

ERRORS_SCRIPT = textwrap.dedent("""
    import gc, json, os, sys, threading
    import cosim

    ssp, faulty, rogue, missing, cases = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4], {}
    tmp = os.environ["TMPDIR"]

    def ours():
        return sorted(n for n in os.listdir(tmp) if n.startswith("cosim-"))

    # The check can see a leak: a loaded sweep holds its unpacked system under TMPDIR.
    held = cosim._open_sweep(cosim._sweep_arguments(ssp, 1.0, None, {"controller.k1": [1.0]},
        None, None, None, None, None, None, None, "gauss-seidel", None, None))
    seen_while_loaded = ours()
    del held
    gc.collect()

    def case(name, call):
        try:
            call()
        except cosim.Error as e:
            cases[name] = {"message": str(e), "partial": len(getattr(e, "partial", []))}
        else:
            cases[name] = None

    case("missing", lambda: cosim.run(missing))
    case("parameter", lambda: cosim.run(ssp, params={"controller.nope": 1.0}))
    case("value", lambda: cosim.run(ssp, params={"controller.k1": "fast"}))
    case("parameter_set", lambda: cosim.run(ssp, parameter_set="fig9"))
    case("interval", lambda: cosim.run(ssp, stop=1.0, output_interval=0.0015))
    case("failing", lambda: cosim.run(faulty))
    case("panicking", lambda: cosim.run(faulty, params={"Faulty.mode": 2}))
    # Rogue's ways to fail in fmi2DoStep or after it (mode 4 hangs, 5 crashes the process).
    for mode in (1, 2, 3, 6, 9):
        case(f"rogue{mode}", lambda: cosim.run(rogue, params={"mode": mode}))
    case("info", lambda: cosim.info(missing))
    case("sweep_missing", lambda: cosim.sweep(missing, grid={"plant.m2": [1.0]}))
    case("sweep_parameter", lambda: cosim.sweep(ssp, stop=1.0, grid={"plant.q1": [1.0]}))
    case("sweep_all_failed", lambda: cosim.sweep(faulty, stop=1.0,
        grid={"Faulty.fault_time": [0.25]}, metrics={"torque": ["Faulty.y"],
        "error": ["Faulty.y"]}))
    gc.collect()
    print(json.dumps({"cases": cases, "seen_while_loaded": seen_while_loaded,
                      "left": ours()}))
""")


def test_failures_raise_cosim_error_with_the_command_lines_message(ssp, faulty, rogue,
                                                                   tmp_path):
    private = tmp_path / "tmp"
    private.mkdir()
    missing = tmp_path / "no" / "such.ssp"
    env = {**os.environ, "TMPDIR": str(private)}
    done = subprocess.run([sys.executable, "-c", ERRORS_SCRIPT, str(ssp), str(faulty),
                           str(rogue), str(missing)], capture_output=True, text=True, env=env,
                          timeout=300)
    # No crash: the child ran to its end and said what it saw.
    assert done.returncode == 0, f"exit {done.returncode}: {done.stderr[-2000:]}"
    report = json.loads(done.stdout.strip().splitlines()[-1])
    assert any(n.startswith("cosim-ssp-") for n in report["seen_while_loaded"])
    assert report["left"] == [], "temporary directories left behind"
    assert sorted(os.listdir(private)) == []
    cases = report["cases"]
    assert all(c is not None for c in cases.values()), [k for k, c in cases.items() if c is None]

    out = tmp_path / "out.csv"

    def message(name):
        return cases[name]["message"]

    assert message("missing") == cli_error("run", missing, "--out", out)
    assert message("parameter") == cli_error("run", ssp, "--param", "controller.nope=1.0",
                                             "--out", out)
    assert message("value") == cli_error("run", ssp, "--param", "controller.k1=fast",
                                         "--out", out)
    assert message("parameter_set") == cli_error("run", ssp, "--parameter-set", "fig9",
                                                 "--out", out)
    assert message("interval") == cli_error("run", ssp, "--stop", "1", "--output-interval",
                                            "0.0015", "--out", out)
    assert message("info") == cli_error("info", missing)
    assert message("sweep_missing") == cli_error("sweep", missing, "--grid", "plant.m2=1",
                                                 "--out", out)
    assert message("sweep_parameter") == cli_error("sweep", ssp, "--stop", "1", "--grid",
                                                   "plant.q1=1", "--out", out)
    assert not out.exists()
    # A run that fails midway: the command line's message, less where it kept the rows, and
    # those rows in `partial`.
    midway = [("failing", faulty, []), ("panicking", faulty, ["--param", "Faulty.mode=2"])]
    midway += [(f"rogue{m}", rogue, ["--param", f"mode={m}"]) for m in (1, 2, 3, 6, 9)]
    for name, fmu, flags in midway:
        failed = tmp_path / f"{name}.csv"
        text = cli_error("run", fmu, *flags, "--out", failed)
        kept = failed.with_name(f"{name}.incomplete.csv")
        rows = cases[name]["partial"]
        assert rows == 51
        assert text == f"{message(name)} (the run is incomplete: {rows} rows kept in {kept})"
        assert "t = 0.5" in message(name)
    # Every run failed: the command line's message, less where it left the runs; an
    # earlier results file stays as it was.
    swept = tmp_path / "all-failed.csv"
    swept.write_text("earlier\n")
    text = cli_error("sweep", faulty, "--stop", "1", "--grid", "Faulty.fault_time=0.25",
                     "--torque", "Faulty.y", "--error", "Faulty.y", "--quiet", "--out", swept)
    journal = swept.with_name("all-failed.incomplete.csv")
    assert text == message("sweep_all_failed").replace(
        "every run failed;",
        f"every run failed: {swept} not written; the runs and their errors are in {journal};"
    ) + f"; {swept} is from an earlier run"
    assert swept.read_text() == "earlier\n"
    assert "fault_time" in journal.read_text().splitlines()[0]


@pytest.mark.parametrize("mode", [7, 8])
def test_an_fmu_that_ends_the_run_warns_as_the_command_line_does(rogue, tmp_path, mode):
    """Rogue ends the simulation at its fault_time (7), or at the step's end without saying
    when (8): the rows so far, complete, and the command line's note as a warning."""
    with pytest.warns(UserWarning) as caught:
        result = cosim.run(rogue, params={"mode": mode})
    out = tmp_path / "ended.csv"
    done = cli("run", rogue, "--param", f"mode={mode}", "--out", out)
    assert [str(w.message) for w in caught] == done.stderr.strip().splitlines()
    assert "ended the simulation at t = 0.5" in str(caught[0].message)
    assert_same_as_csv(result, out)


def test_a_failed_run_keeps_its_rows_as_the_command_line_does(faulty, tmp_path):
    with pytest.raises(cosim.Error) as raised:
        cosim.run(faulty)
    partial = raised.value.partial
    out = tmp_path / "f.csv"
    cli_error("run", faulty, "--out", out)
    assert_same_as_csv(partial, tmp_path / "f.incomplete.csv")
    assert partial["time"][-1] == 0.5


INTERRUPT_SCRIPT = textwrap.dedent("""
    import gc, os, sys
    import cosim

    ssp, what, stopped = sys.argv[1], sys.argv[2], False
    print("started", flush=True)
    try:
        if what == "run":
            cosim.run(ssp, stop=20000.0, output_interval=10.0)
        else:
            cosim.sweep(ssp, stop=10.0, random={"plant.m2": (1.0, 3.0)}, samples=5000,
                        threads=2)
    except KeyboardInterrupt:
        stopped = True
    gc.collect()
    print("interrupted" if stopped else "finished", flush=True)
    print(" ".join(n for n in os.listdir(os.environ["TMPDIR"]) if n.startswith("cosim-")))
""")


@pytest.mark.parametrize("what", ["run", "sweep"])
def test_ctrl_c_stops_a_run_and_an_in_process_sweep(ssp, tmp_path, what):
    """SIGINT a second into a run of 2e7 steps, or a sweep of 5000 runs (a minute or more
    each): KeyboardInterrupt within seconds, and the unpacked system is gone."""
    private = tmp_path / "tmp"
    private.mkdir()
    child = subprocess.Popen([sys.executable, "-c", INTERRUPT_SCRIPT, str(ssp), what],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             env={**os.environ, "TMPDIR": str(private)})
    try:
        assert child.stdout.readline().strip() == "started"
        time.sleep(1.0)
        sent = time.perf_counter()
        child.send_signal(signal.SIGINT)
        out, err = child.communicate(timeout=60)
        took = time.perf_counter() - sent
    finally:
        if child.poll() is None:
            child.kill()
            child.communicate()
    assert child.returncode == 0, err[-2000:]
    lines = out.splitlines()
    assert lines[0] == "interrupted", out
    assert took < 10.0, f"KeyboardInterrupt came {took:.1f} s after SIGINT"
    assert lines[1:] in ([], [""]), f"left behind: {lines[1:]}"
    assert sorted(os.listdir(private)) == []


def test_the_readme_example_runs(ssp):
    """README's five-line example, as written there, from the repository's root."""
    readme = (ROOT / "README.md").read_text()
    section = readme[readme.index("\n## Python\n"):]
    section = section[:section.index("\n## ", 1)]
    code = section[section.index("```python\n") + len("```python\n"):]
    code = code[:code.index("```")]
    assert len(code.strip().splitlines()) == 5
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    lines = done.stdout.splitlines()
    final = cosim.run(ssp, parameter_set="fig6")
    assert lines[0] == " ".join(str(v) for v in (final["time"][-1], final["plant.q1"][-1],
                                                   final["controller.tau1"].max()))
    # The frame's header and its four runs.
    assert lines[1].split() == ["controller.k1", "controller.err1.settling_time", "error"]
    assert [line.split()[:2] for line in lines[2:]] == [["0", "10.0"], ["1", "20.0"],
                                                        ["2", "30.0"], ["3", "40.0"]]


def test_sweep_metrics_of_any_variable_and_defaults_for_a_foreign_fmu(tmp_path):
    """`metrics={"max": [...]}` is `--metric max=...`; with no metrics, a system without the
    arm's columns reports each output's final value, as the command line does."""
    fmu = fmu_path("test/Feedthrough.fmu")
    grid = {"k": [1.0, 2.0]}
    flags = ["--stop", "1", "--step", "0.5", "--param", "u=3", "--grid", "k=1,2"]
    asked = cosim.sweep(fmu, stop=1, step=0.5, params={"u": 3}, grid=grid, threads=2,
                        metrics={"max": ["y"], "final": "y"})
    assert list(asked.columns) == ["run", "k", "y.final", "y.max", "error"]
    assert_frame_is_csv(asked, cli_sweep(tmp_path, fmu, [*flags, "--metric", "final=y",
                                                         "--metric", "max=y"]))
    assert asked["y.final"].tolist() == [3.0, 6.0]
    default = cosim.sweep(fmu, stop=1, step=0.5, params={"u": 3}, grid=grid, threads=2)
    assert_frame_is_csv(default, cli_sweep(tmp_path, fmu, flags))
    assert list(default.columns) == ["run", "k", "y.final", "error"]
    with pytest.raises(cosim.Error, match=r"metrics: unknown key 'median'"):
        cosim.sweep(fmu, stop=1, step=0.5, grid=grid, metrics={"median": ["y"]})


def test_info_names_a_single_fmus_component_as_a_run_names_its_instance():
    """The modelIdentifier, never a modelName with spaces; the model name stays the system's."""
    fmu = REFERENCE.parent / "VanDerPol.fmu"
    described = cosim.info(fmu)
    assert described["system"] == "Van der Pol oscillator"
    assert [c["name"] for c in described["components"]] == ["VanDerPol"]
    assert "x0" in cosim.run(fmu, stop=0.1, step=0.05).dtype.names
