"""Needs the third-party FMU corpus beside the checkout (`../shared/fmus`, or COSIM_CORPUS): the
FMI 3.0 Reference FMU Feedthrough and its input file; skipped when it is absent, failed then
under CI=true.

FMI 3.0's UInt32, Int64 and UInt64 through `cosim.run`: each column has the variable's own NumPy
type (uint32, int64, uint64) and holds the values the Reference input file drives in, to the last
digit, as fmpy 0.3.32's `simulate_fmu` of the same FMU and file gives them."""

import csv
import os

import numpy as np
import pytest
from fmpy import simulate_fmu

from conftest import ROOT
from corpus import CORPUS

import cosim

REFERENCE = CORPUS / "reference-fmus"
FMU = REFERENCE / "3.0" / "Feedthrough.fmu"
INPUT = REFERENCE / "results" / "Feedthrough" / "Feedthrough_in.csv"
WIDE = {"UInt32": np.uint32, "Int64": np.int64, "UInt64": np.uint64}


def needs_corpus() -> None:
    if FMU.is_file() and INPUT.is_file():
        return
    message = f"the FMI 3.0 Reference FMU Feedthrough is not in the corpus ({os.path.relpath(FMU, ROOT)})"
    if os.environ.get("CI") == "true":
        pytest.fail(message + "; under CI=true it is required")
    pytest.skip(message)


def given() -> dict[str, list[int]]:
    with open(INPUT, newline="") as f:
        rows = list(csv.reader(f))
    return {name: [int(r[i]) for r in rows[1:]] for i, name in enumerate(rows[0]) if i > 0}


def test_wide_columns_have_their_own_dtype_and_every_digit():
    needs_corpus()
    result = cosim.run(str(FMU), stop=2.0, step=0.1, input=str(INPUT))
    inputs = given()
    assert len(result) == 21
    for ty, dtype in WIDE.items():
        column = result[f"{ty}_output"]
        assert column.dtype == np.dtype(dtype), ty
        # Python ints compare exactly, whatever their size.
        expected = [inputs[f"{ty}_input"][0 if t < 1.0 else 1] for t in result["time"]]
        assert [int(v) for v in column] == expected, ty
    # The 32-bit Integers stay int32, as for FMI 2.0.
    assert result["Int32_output"].dtype == np.dtype(np.int32)
    assert int(result["UInt64_output"][-1]) == 2**64 - 1
    assert int(result["Int64_output"][0]) == -(2**63)


def test_the_same_values_as_fmpy_where_fmpy_keeps_them():
    """fmpy records a row before that point's inputs are set, which "Inputs from a file" says
    cosim does not: its row at t = 1 still shows the first input row, for the 8-bit column as
    for the wide ones. And fmpy reads the file's UInt64 2^64 - 1 as a double and its cast to
    UInt64 gives 0; cosim reads integer text exactly."""
    needs_corpus()
    ours = cosim.run(str(FMU), stop=2.0, step=0.1, input=str(INPUT))
    names = ["Int8_output", "UInt32_output", "Int64_output", "UInt64_output"]
    signals = np.genfromtxt(INPUT, delimiter=",", names=True, dtype=None, encoding=None)
    with pytest.warns(RuntimeWarning):
        theirs = simulate_fmu(str(FMU), stop_time=2.0, output_interval=0.1, input=signals,
                              output=names)
    assert len(theirs) == len(ours)
    at_one = int(np.flatnonzero(ours["time"] == 1.0)[0])
    for name in names[:3]:
        a, b = [int(v) for v in ours[name]], [int(v) for v in theirs[name]]
        assert b[:at_one] + b[at_one + 1:] == a[:at_one] + a[at_one + 1:], name
        assert b[at_one] == a[at_one - 1] != a[at_one], name
    uint64 = [int(v) for v in theirs["UInt64_output"]]
    assert uint64 == [0] * len(uint64)
    assert int(ours["UInt64_output"][-1]) == 2**64 - 1


def test_a_text_column_is_refused_before_the_run_and_the_file_stays(tmp_path):
    """Python's result is a NumPy record array of numbers: a String or Binary column is
    refused in one message naming it, before anything is written (the command line records
    them in CSV files)."""
    needs_corpus()
    out = tmp_path / "r.csv"
    with pytest.raises(cosim.Error) as refused:
        cosim.run(str(FMU), stop=1.0, step=0.5, variables=["Binary_output"], out=str(out))
    assert "Binary_output" in str(refused.value)
    assert "\n" not in str(refused.value)
    assert not out.exists()
    assert list(tmp_path.iterdir()) == [], "a refused run left a file behind"
