"""Needs the third-party corpus beside the checkout (`../shared/fmus`, or COSIM_CORPUS): the
Reference FMUs of FMI 1.0 (`1.0/me`), 2.0 and 3.0 run as Model Exchange by `cosim run --interface-type me`
and by fmpy 0.3.32's `simulate_fmu(fmi_type='ModelExchange')`, at the same tolerance and
output interval, with both solvers. Skipped where the corpus is absent, failing then under
CI=true.

- Euler: the same arithmetic (one forward Euler step per output interval, state events at
  the end of the step, time events landed on), so the rows must be equal bit for bit.
- CVode: both hosts run SUNDIALS' CVODE (BDF, dense Newton, atol = nominal * rtol, the
  longest step a 50th of the interval), but ours stops CVODE at every output point
  (CVodeSetStopTime) where fmpy lets it step past and interpolates, so the step sequences
  differ and the rows agree to the tolerance's reach, not to the bit. Each host's error is
  measured against a reference at rtol 1e-10: ours must be no larger than twice fmpy's,
  and the two hosts within 100 rtol times the size of the variable of each other (a
  global error over hundreds of steps and several restarts at events; a missed or late
  event, or a tolerance that does not reach the solver, gives differences of 1e-2 and
  more).
"""

from __future__ import annotations

import csv
import os
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest

from binaries import cosim_binary
from corpus import CORPUS

fmpy = pytest.importorskip("fmpy")

REFERENCE = CORPUS / "reference-fmus"
# FMI 1.0's Model Exchange FMUs are in a folder of their own (FMI 1.0 has one interface per
# FMU), and have no DefaultExperiment step: both hosts are given the 2.0 FMUs' interval.
VERSIONS = ["1.0", "2.0", "3.0"]
# Model, output interval (the FMI 2.0 DefaultExperiment's step).
MODELS = [("Dahlquist", 0.1), ("BouncingBall", 0.01), ("Stair", 0.2), ("VanDerPol", 0.01)]
RTOL = 1e-5


def fmu(version: str, model: str) -> Path:
    folder = REFERENCE / "1.0" / "me" if version == "1.0" else REFERENCE / version
    path = folder / f"{model}.fmu"
    if not path.exists():
        message = f"the Reference FMUs are not at {path}"
        if os.environ.get("CI") == "true":
            pytest.fail(message + "; under CI=true the corpus is required")
        pytest.skip(message)
    return path


def ours(path: Path, args: list[str]) -> dict[str, np.ndarray]:
    with tempfile.TemporaryDirectory() as directory:
        out = Path(directory) / "r.csv"
        done = subprocess.run(
            [str(cosim_binary()), "run", str(path), "--interface-type", "me", *args,
             "--out", str(out)],
            capture_output=True, text=True)
        assert done.returncode == 0, done.stderr
        with open(out, newline="") as f:
            rows = list(csv.reader(f))
    header, values = rows[0], np.array([[float(v) for v in row] for row in rows[1:]])
    # `Model.variable` to fmpy's `variable`.
    return {name.split(".", 1)[-1] if i else name: values[:, i] for i, name in enumerate(header)}


def theirs(path: Path, solver: str, interval: float, rtol: float = RTOL) -> dict[str, np.ndarray]:
    result = fmpy.simulate_fmu(str(path), fmi_type="ModelExchange", solver=solver,
                               output_interval=interval, step_size=interval,
                               relative_tolerance=rtol, record_events=False)
    return {name: np.asarray(result[name], dtype=float) for name in result.dtype.names}


def shared(a: dict, b: dict) -> list[str]:
    """Our columns, each of which fmpy must have too (fmpy adds columns of its own for
    display units, FMI 3.0 BouncingBall's `h_ft`)."""
    missing = [name for name in a if name not in b]
    assert not missing, f"fmpy has no {missing}"
    return [name for name in a if name != "time"]


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("model,interval", MODELS)
def test_euler_rows_are_fmpys_bit_for_bit(version, model, interval):
    path = fmu(version, model)
    a = ours(path, ["--solver", "euler", "--step", str(interval)])
    b = theirs(path, "Euler", interval)
    n = len(b["time"])
    if model == "Stair":
        # Stair ends the simulation at 9 s: fmpy stops without a row there, cosim records
        # the state it ended in (docs/semantics.md, "How a run ends").
        assert len(a["time"]) == n + 1 and a["time"][-1] == 9.0 and a["counter"][-1] == 10
    else:
        assert len(a["time"]) == n
    for name in ["time", *shared(a, b)]:
        assert np.array_equal(a[name][:n], b[name]), f"{model} {name}"


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("model,interval", MODELS)
def test_cvode_rows_agree_with_fmpys_within_the_tolerance(version, model, interval):
    path = fmu(version, model)
    a = ours(path, ["--step", str(interval), "--tolerance", str(RTOL)])
    b = theirs(path, "CVode", interval)
    n = len(b["time"])
    assert np.array_equal(a["time"][:n], b["time"])
    if model == "Stair":
        # Piecewise constant: the time events are the whole result, and equal.
        assert np.array_equal(a["counter"][:n], b["counter"])
        return
    fine = theirs(path, "CVode", interval, rtol=1e-10)
    for name in shared(a, b):
        scale = max(1.0, float(np.max(np.abs(fine[name]))))
        between = float(np.max(np.abs(a[name] - b[name])))
        assert between <= 100 * RTOL * scale, f"{model} {name}: {between}"
        if model == "BouncingBall" and name == "v":
            # At a bounce the speed jumps by 2 |v|: a row just after it compares the event
            # times of the hosts, not their accuracy, so only the bound above holds there.
            continue
        error_ours = float(np.max(np.abs(a[name] - fine[name])))
        error_theirs = float(np.max(np.abs(b[name] - fine[name])))
        assert error_ours <= 2 * error_theirs + 1e-12, f"{model} {name}: {error_ours} {error_theirs}"


def without_repeats(rows: dict[str, np.ndarray], names: list[str]) -> dict[str, np.ndarray]:
    """fmpy's Euler compares each step's indicators with those it read before the last
    event's reset (its solver's `reset` does nothing), so the step after a bounce shows a
    second, empty event: the same row twice. Dropping such repeats leaves the events."""
    keep = [0]
    for i in range(1, len(rows["time"])):
        if not all(rows[n][i] == rows[n][i - 1] for n in ["time", *names]):
            keep.append(i)
    return {n: rows[n][keep] for n in rows}


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("model,interval", [("BouncingBall", 0.01), ("Stair", 0.3)])
def test_record_events_rows_are_fmpys_with_euler(version, model, interval):
    path = fmu(version, model)
    a = ours(path, ["--solver", "euler", "--step", str(interval), "--record-events"])
    b = theirs_events(path, interval)
    names = shared(a, b)
    b = without_repeats(b, names)
    n = len(b["time"])
    if model == "Stair":
        # fmpy ends at the event that terminates (9 s) with the row before it; cosim adds
        # the state it ended in, as without --record-events.
        assert len(a["time"]) == n + 1 and a["time"][-1] == a["time"][-2] == 9.0
    else:
        assert len(a["time"]) == n
    for name in ["time", *names]:
        assert np.array_equal(a[name][:n], b[name]), f"{model} {name}"


def theirs_events(path: Path, interval: float) -> dict[str, np.ndarray]:
    result = fmpy.simulate_fmu(str(path), fmi_type="ModelExchange", solver="Euler",
                               output_interval=interval, step_size=interval,
                               relative_tolerance=RTOL, record_events=True)
    return {name: np.asarray(result[name], dtype=float) for name in result.dtype.names}
