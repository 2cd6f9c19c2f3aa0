"""`cosim run --out r.mat` read by two readers that are not ours, scipy.io.loadmat (the
MATLAB level 4 layer) and DyMat (the Dymola/OpenModelica trajectory layer on top), against
the CSV of the same run: every value the same float64, bit for bit."""

from __future__ import annotations

import subprocess

import numpy as np
import scipy.io
import DyMat

from binaries import cosim_binary
from conftest import fmu_path

# Outputs of both components, two parameters (data_1) and an Integer parameter.
VARIABLES = "plant.q1,plant.m1,controller.tau1,plant.dq2,plant.l2,controller.variant"


def run(out, stop="0.2"):
    done = subprocess.run(
        [str(cosim_binary()), "run", str(fmu_path("ArmControl.ssp")), "--parameter-set", "fig6",
         "--stop", stop, "--step", "0.001", "--variables", VARIABLES, "--out", str(out)],
        capture_output=True, text=True)
    assert done.returncode == 0, done.stderr


def read_csv(path):
    lines = path.read_text().splitlines()
    names = lines[0].split(",")
    # float() of Rust's shortest round-trip text is the exact float64 written.
    rows = np.array([[float(x) for x in line.split(",")] for line in lines[1:]])
    return names, rows


def same_bits(a, b):
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    return a.shape == b.shape and np.array_equal(a.view(np.uint64), b.view(np.uint64))


def test_scipy_reads_the_matrices_with_the_csv_values(tmp_path):
    run(tmp_path / "r.csv")
    run(tmp_path / "r.mat")
    names, rows = read_csv(tmp_path / "r.csv")
    m = scipy.io.loadmat(tmp_path / "r.mat", chars_as_strings=False)
    aclass = ["".join(r).rstrip("\0 ") for r in m["Aclass"]]
    assert aclass == ["Atrajectory", "1.1", "", "binTrans"]
    # binTrans: one column of characters per variable.
    stored = ["".join(c).rstrip("\0 ") for c in m["name"].T]
    assert stored == names
    info = m["dataInfo"]
    assert info.dtype == np.int32 and info.shape == (4, len(names))
    for j, name in enumerate(names):
        block, index = info[0, j], info[1, j]
        column = rows[:, j]
        if name == "time":
            assert (block, index) == (0, 1)
            continue
        data = m[f"data_{block}"]
        if block == 1:
            # A parameter: its value at the first and at the last row.
            assert name in ("plant.m1", "plant.l2", "controller.variant"), name
            assert same_bits(data[index - 1], column[[0, -1]]), name
            assert same_bits(data[0], rows[[0, -1], 0])
        else:
            assert block == 2
            assert same_bits(data[index - 1], column), name
    assert same_bits(m["data_2"][0], rows[:, 0])
    assert m["data_2"].shape == (len(names) - 3, len(rows))


def test_dymat_reads_every_variable_with_its_unit_and_the_csv_values(tmp_path):
    run(tmp_path / "r.csv")
    run(tmp_path / "r.mat")
    names, rows = read_csv(tmp_path / "r.csv")
    d = DyMat.DyMatFile(str(tmp_path / "r.mat"))
    assert sorted(d.names()) == sorted(names[1:])
    for j, name in enumerate(names[1:], start=1):
        values, time = d.data(name), d.abscissa(name, valuesOnly=True)
        if d.block(name) == 1:
            assert same_bits(values, rows[[0, -1], j]), name
            assert same_bits(time, rows[[0, -1], 0])
        else:
            assert same_bits(values, rows[:, j]), name
            assert same_bits(time, rows[:, 0])
    assert d.description("plant.q1") == "Joint angle of link 1 [rad]"
    assert d.description("controller.tau1").endswith(" [N.m]")
    assert d.description("plant.m1") == "Mass of link 1 [kg]"


def test_python_run_out_writes_the_command_lines_files_byte_for_byte(tmp_path):
    import cosim

    for name in ("r.csv", "r.mat"):
        run(tmp_path / f"cli-{name}")
        rows = cosim.run(fmu_path("ArmControl.ssp"), parameter_set="fig6", stop=0.2,
                         step=0.001, variables=VARIABLES.split(","), out=tmp_path / f"py-{name}")
        assert (tmp_path / f"py-{name}").read_bytes() == (tmp_path / f"cli-{name}").read_bytes()
    # The rows returned are those written.
    d = DyMat.DyMatFile(str(tmp_path / "py-r.mat"))
    assert same_bits(d.data("plant.q1"), rows["plant.q1"])
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "cli-r.csv", "cli-r.mat", "py-r.csv", "py-r.mat"]


def test_python_run_out_keeps_a_failed_runs_rows_as_name_incomplete_mat(tmp_path):
    import cosim

    out = tmp_path / "f.mat"
    try:
        cosim.run(fmu_path("test/Rogue.fmu"), stop=1.0, step=0.1, out=out,
                  params={"Rogue.mode": 1, "Rogue.fault_time": 0.5})
    except cosim.Error as e:
        message, partial = str(e), e.partial
    else:
        raise AssertionError("the Rogue FMU's fault did not end the run")
    assert "f.incomplete.mat" in message, message
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.incomplete.mat", "f.incomplete.txt"]
    m = scipy.io.loadmat(tmp_path / "f.incomplete.mat")
    assert same_bits(m["data_2"][0], partial["time"])
