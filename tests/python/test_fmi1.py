"""Needs the third-party FMU corpus beside the checkout (`../shared/fmus`, or COSIM_CORPUS): the
Reference FMUs built as FMI 1.0 (`reference-fmus/1.0/cs` and `me`) and their reference results
(`reference-fmus/results`); skipped when it is absent, failed then under CI=true.

FMI 1.0 Co-Simulation in `cosim run` against fmpy 0.3.32's `simulate_fmu`, which runs the same
binaries through its own FMI 1.0 importer:

- every CS FMU at fmpy's own output interval (FMI 1.0 has no DefaultExperiment step, so fmpy
  picks `auto_interval(stop - start)`; cosim gets it as --step): both hosts make the same
  fmiDoStep calls, so every recorded value agrees bit for bit;
- each against the Reference FMUs' own results (made by their FMI 2.0/3.0 builds of the same
  model code) at the results' grid, bit for bit, except Stair past 9 s: FMI 1.0 CS has no way
  for a slave to end the run, so Stair steps on to 10 s, counter 11, and logs that it cannot
  count past 10;
- Feedthrough with an input file, each input type FMI 1.0 has: cosim's row t_k holds the
  inputs of t_k (it sets them before it reads), fmpy's row t_(k+1) holds them (it records
  right after the step, before it applies the next point's inputs; see test_input_file.py);
- `--isolate` gives the in-process bytes; `cosim info` shows the description.

FMI 1.0 Model Exchange (`1.0/me`), integrated by cosim's own solvers:

- each model's run is the FMI 2.0 Model Exchange run of the same model by cosim, bit for
  bit, with CVODE and with Euler (fmpy's CVode and Euler runs of the same FMUs are compared
  in test_model_exchange_host.py);
- Feedthrough and Stair, whose values no solver error reaches, are the reference results
  and fmpy's rows bit for bit (but for the state Stair's terminating event leaves at 9 s,
  which fmpy does not record);
- `cosim info` says Model Exchange, with its counts; Co-Simulation of it is refused in one
  line;
- the Python module's `cosim.run(interface_type="me")` gives the command line's values bit
  for bit, and refuses `adaptive=` as it does.
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.simulation import Input
from fmpy.util import auto_interval, read_csv

from binaries import cosim_binary
from conftest import ROOT

CORPUS = Path(os.environ.get("COSIM_CORPUS", ROOT.parent / "shared" / "fmus"))
FMI1 = CORPUS / "reference-fmus" / "1.0"
RESULTS = CORPUS / "reference-fmus" / "results"
MODELS = ["BouncingBall", "Dahlquist", "Feedthrough", "Resource", "Stair", "VanDerPol"]


def needs_corpus() -> None:
    if FMI1.is_dir() and RESULTS.is_dir():
        return
    message = f"the FMI 1.0 Reference FMUs are not in the corpus ({os.path.relpath(FMI1, ROOT)})"
    if os.environ.get("CI") == "true":
        pytest.fail(message + "; under CI=true they are required")
    pytest.skip(message)


def fmu(model: str, kind: str = "cs") -> Path:
    needs_corpus()
    return FMI1 / kind / f"{model}.fmu"


def experiment(path: Path) -> tuple[float, float]:
    de = read_model_description(str(path)).defaultExperiment
    return float(de.startTime), float(de.stopTime)


def cosim(path: Path, out: Path, start: float, stop: float, step: float,
          *extra: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(cosim_binary()), "run", str(path), "--start", repr(start), "--stop", repr(stop),
         "--step", repr(step), "--out", str(out), *extra],
        capture_output=True, text=True)


def table(path: Path) -> np.ndarray:
    return np.genfromtxt(path, delimiter=",", names=True, deletechars="", replace_space=" ", dtype=None,
                         encoding="utf-8")


def bits(values) -> list[str]:
    return [float(v).hex() for v in values]


def column(ours: np.ndarray, name: str) -> np.ndarray:
    # A single FMU's columns are its bare variable names, as fmpy's.
    return ours[name]


@pytest.mark.parametrize("model", MODELS)
def test_runs_bit_for_bit_as_fmpy_at_fmpys_interval(model, tmp_path):
    path = fmu(model)
    start, stop = experiment(path)
    interval = float(auto_interval(stop - start))
    done = cosim(path, tmp_path / "cosim.csv", start, stop, interval)
    assert done.returncode == 0, done.stderr
    ours = table(tmp_path / "cosim.csv")
    theirs = simulate_fmu(str(path), start_time=start, stop_time=stop)
    assert bits(ours["time"]) == bits(theirs["time"])
    compared = [n for n in theirs.dtype.names if n != "time"]
    assert compared, f"{model}: fmpy recorded nothing to compare"
    for name in compared:
        assert bits(column(ours, name)) == bits(theirs[name].astype(float)), name


@pytest.mark.parametrize("model", MODELS)
def test_agrees_with_the_reference_results(model, tmp_path):
    path = fmu(model)
    reference = table(RESULTS / model / f"{model}_out.csv")
    start, stop = experiment(path)
    grid = float(f"{reference['time'][1] - reference['time'][0]:.12g}")
    done = cosim(path, tmp_path / "cosim.csv", start, stop, grid, "--verbose")
    assert done.returncode == 0, done.stderr
    ours = table(tmp_path / "cosim.csv")
    rows = len(reference["time"])
    assert bits(ours["time"][:rows]) == bits(reference["time"])
    names = [n for n in reference.dtype.names if n in ours.dtype.names]
    assert names, f"{model}: no column in common with the reference"
    for name in names:
        expected = reference[name]
        if expected.dtype.kind in "US":
            continue  # String and Binary: compared as text by cosim_text.rs
        if expected.dtype.kind == "b":
            expected = expected.astype(float)
        assert bits(column(ours, name)[:rows]) == bits(expected.astype(float)), name
    if model == "Stair":
        # The FMI 2.0 and 3.0 Stair end the run at 9 s, where the reference ends; the FMI
        # 1.0 one cannot, steps on to the stop time and counts once more at 10 s.
        assert reference["time"][-1] == 9.0 and stop == 10.0
        after = ours["time"] > 9.0
        counter = column(ours, "counter")
        assert ours["time"][-1] == stop
        assert list(counter[after][:-1]) == [10] * (int(after.sum()) - 1)
        assert counter[-1] == 11
        assert 'Variable "counter" cannot be incremented for values >= 10.' in done.stderr
    else:
        assert len(ours["time"]) == rows


INPUT = """\
"time","Float64_continuous_input","Float64_discrete_input","Int32_input","Boolean_input","Enumeration_input"
0,0.25,0.5,-3,0,1
0.5,1,1.5,4,1,2
0.5,2,2.5,5,0,1
1.2,3.3,-7.25,-2147483648,1,2
1.7,-1,1e300,2147483647,0,1
"""


def fmpy_applied(signals: np.ndarray, name: str, discrete: bool, times) -> list[float]:
    """What fmpy's simulateCS sets `name` to at each time: Input.apply(after_event=True)."""
    values = np.stack([signals[name]])
    return [float(Input.interpolate(t, signals["time"], values, discrete=discrete,
                                    after_event=True)[0][0]) for t in times]


def test_feedthrough_with_an_input_file_echoes_what_fmpy_sets(tmp_path):
    path = fmu("Feedthrough")
    input_file = tmp_path / "in.csv"
    input_file.write_text(INPUT)
    start, stop, step = 0.0, 2.0, 0.1
    done = cosim(path, tmp_path / "cosim.csv", start, stop, step, "--input", str(input_file))
    assert done.returncode == 0, done.stderr
    ours = table(tmp_path / "cosim.csv")
    signals = read_csv(str(input_file))
    columns = {"Float64_continuous": False, "Float64_discrete": True, "Int32": True,
               "Boolean": True, "Enumeration": True}
    theirs = simulate_fmu(str(path), start_time=start, stop_time=stop, output_interval=step,
                          input=signals, output=[f"{c}_output" for c in columns])
    assert bits(ours["time"]) == bits(theirs["time"])
    for name, discrete in columns.items():
        echoed = column(ours, f"{name}_output")
        expected = fmpy_applied(signals, f"{name}_input", discrete, ours["time"])
        if name != "Float64_continuous" and name != "Float64_discrete":
            expected = [float(int(v)) for v in expected]  # fmpy casts to the setter's type
        assert bits(echoed) == bits(expected), name
        # fmpy's row t_(k+1) holds what it set at t_k; its first row is the start values'.
        assert bits(echoed[:-1]) == bits(theirs[f"{name}_output"][1:].astype(float)), name
    # The file changes every type at least once, so the comparison is not of constants.
    assert all(len(set(column(ours, f"{c}_output"))) > 1 for c in columns)


def test_isolated_run_writes_the_in_process_bytes(tmp_path):
    path = fmu("VanDerPol")
    start, stop = experiment(path)
    runs = []
    for extra in ((), ("--isolate",)):
        out = tmp_path / f"run{len(runs)}.csv"
        done = cosim(path, out, start, stop, 0.01, *extra)
        assert done.returncode == 0, done.stderr
        runs.append(out.read_bytes())
    assert runs[0] == runs[1]


def test_info_shows_the_fmi1_description_in_fmi1_words():
    path = fmu("Feedthrough")
    done = subprocess.run([str(cosim_binary()), "info", str(path)], capture_output=True,
                          text=True)
    assert done.returncode == 0, done.stderr
    assert "(FMI 1.0, modelIdentifier Feedthrough," in done.stdout
    rows = {line.split()[0]: line.split()[1:3] for line in done.stdout.splitlines()
            if line.startswith("  ") and not line.strip().startswith("name")}
    # As FMI 1.0 declares them, not as the FMI 2.0 notions a run maps them to.
    assert rows["time"] == ["internal", "continuous"]
    assert rows["Float64_tunable_parameter"] == ["internal", "parameter"]
    assert rows["Int32_input"] == ["input", "discrete"]
    assert rows["Enumeration_output"] == ["output", "discrete"]


ME_MODELS = ["BouncingBall", "Dahlquist", "Feedthrough", "Stair", "VanDerPol"]
# The FMI 2.0 DefaultExperiment steps, which FMI 1.0 cannot say: both versions run at them.
FMI2_STEP = {"BouncingBall": 0.01, "Dahlquist": 0.1, "Feedthrough": 0.1, "Stair": 0.2,
             "VanDerPol": 0.01}


def bare(ours: np.ndarray, name: str) -> np.ndarray:
    """The column of `name`, with or without its `instance.` prefix."""
    found = [c for c in ours.dtype.names if c == name or c.split(".", 1)[-1] == name]
    assert len(found) == 1, (name, ours.dtype.names)
    return ours[found[0]]


def bare_names(ours: np.ndarray) -> list[str]:
    return [c.split(".", 1)[-1] for c in ours.dtype.names if c != "time"]


@pytest.mark.parametrize("solver", ["cvode", "euler"])
@pytest.mark.parametrize("model", ME_MODELS)
def test_model_exchange_is_the_fmi2_model_exchange_run_bit_for_bit(model, solver, tmp_path):
    # The same model code behind another version's calls, integrated by the same solver
    # code: any difference would be the FMI 1.0 calls' (an event info read wrongly, a state
    # set at the wrong time), so the two must agree to the bit.
    path = fmu(model, kind="me")
    start, stop = experiment(path)
    step = FMI2_STEP[model]
    args = ("--solver", solver, "--tolerance", "1e-5")
    runs = []
    for version, source in (("1.0", path), ("2.0", CORPUS / "reference-fmus" / "2.0" / f"{model}.fmu")):
        out = tmp_path / f"{version}.csv"
        done = cosim(source, out, start, stop, step, "--interface-type", "me", *args)
        assert done.returncode == 0, done.stderr
        runs.append(table(out))
    one, two = runs
    assert bits(one["time"]) == bits(two["time"])
    names = bare_names(one)
    assert names, model
    for name in names:
        assert bits(bare(one, name)) == bits(bare(two, name)), name
    if model == "Stair":
        # Both end the run at 9 s, on the FMU's terminateSimulation.
        assert one["time"][-1] == 9.0 and bare(one, "counter")[-1] == 10


@pytest.mark.parametrize("model", ["Feedthrough", "Stair"])
def test_model_exchange_is_the_reference_and_fmpys_where_no_solver_error_enters(model, tmp_path):
    # Feedthrough has no states, Stair only time events: whatever the solver, their values
    # are exact, so cosim's rows must be the reference results' and fmpy's bit for bit.
    path = fmu(model, kind="me")
    reference = table(RESULTS / model / f"{model}_out.csv")
    start, stop = experiment(path)
    grid = float(f"{reference['time'][1] - reference['time'][0]:.12g}")
    done = cosim(path, tmp_path / "cosim.csv", start, stop, grid)
    assert done.returncode == 0, done.stderr
    ours = table(tmp_path / "cosim.csv")
    rows = len(reference["time"])
    assert bits(ours["time"][:rows]) == bits(reference["time"])
    names = [n for n in reference.dtype.names if n in bare_names(ours)]
    assert names, f"{model}: no column in common with the reference"
    for name in names:
        expected = reference[name]
        if expected.dtype.kind == "b":
            expected = expected.astype(float)
        assert bits(bare(ours, name)[:rows]) == bits(expected.astype(float)), name
    theirs = simulate_fmu(str(path), fmi_type="ModelExchange", solver="CVode",
                          start_time=start, stop_time=stop, output_interval=grid,
                          relative_tolerance=1e-5, record_events=False)
    n = len(theirs["time"])
    if model == "Stair":
        # fmpy stops at 9 s on terminateSimulation before it records the state the event
        # left (counter 10); cosim records it, as the reference does.
        assert len(ours["time"]) == rows == n + 1 and ours["time"][-1] == 9.0
        assert bare(ours, "counter")[-1] == 10 and theirs["counter"][-1] == 9
    else:
        assert len(ours["time"]) == rows == n
    assert bits(ours["time"][:n]) == bits(theirs["time"])
    for name in [c for c in theirs.dtype.names if c != "time"]:
        assert bits(bare(ours, name)[:n]) == bits(theirs[name].astype(float)), name


def test_info_says_a_model_exchange_fmu_is_one_with_its_counts():
    path = fmu("BouncingBall", kind="me")
    done = subprocess.run([str(cosim_binary()), "info", str(path)], capture_output=True,
                          text=True)
    assert done.returncode == 0, done.stderr
    assert "(FMI 1.0, modelIdentifier BouncingBall," in done.stdout
    assert "model exchange: 2 continuous states, 1 event indicators" in done.stdout
    # No Co-Simulation capabilities for an FMU that has no Co-Simulation.
    assert "capabilities:" not in done.stdout


def test_co_simulation_of_a_model_exchange_fmu_is_refused_in_one_line(tmp_path):
    path = fmu("Dahlquist", kind="me")
    done = cosim(path, tmp_path / "me.csv", 0.0, 1.0, 0.1, "--interface-type", "cs")
    assert done.returncode == 1
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith("error: ") and "Dahlquist.fmu" in lines[0]
    assert lines[0].endswith("so it does not support Co-Simulation")
    assert not (tmp_path / "me.csv").exists()


def test_the_python_module_runs_a_model_exchange_fmu_as_the_command_line_does(tmp_path):
    # The module's own name is taken here by the command-line helper.
    import cosim as module

    path = fmu("VanDerPol", kind="me")
    done = cosim(path, tmp_path / "cli.csv", 0.0, 2.0, 0.01)
    assert done.returncode == 0, done.stderr
    ours = table(tmp_path / "cli.csv")
    result = module.run(str(path), stop=2.0, step=0.01, interface_type="me")
    assert bits(result["time"]) == bits(ours["time"])
    names = bare_names(ours)
    assert names == ["x0", "x1"], names
    for name in names:
        found = [c for c in result.dtype.names if c.split(".", 1)[-1] == name]
        assert len(found) == 1, result.dtype.names
        assert bits(result[found[0]]) == bits(bare(ours, name)), name
    with pytest.raises(module.Error, match="FMI 1.0 has no FMU state"):
        module.run(str(path), stop=2.0, step=0.01, adaptive=1e-3)
