"""The corpus check: every FMU of the third-party corpus beside the checkout (`../shared/fmus`:
the FMI cross-check FMUs and the Reference FMUs with their reference results; see
corpus.py for the layouts and the settings) run by `cosim run`, compared with its reference
result where it has one and with fmpy's `simulate_fmu` always; an FMU that offers Model
Exchange is run that way too, by both hosts, as a case of its own (`<path> (me)`).

Where the hosts or the reference disagree beyond the tolerance, the test fails unless
REASONS says why, for that FMU and that comparison; a reason that is no longer needed fails
too, so the list stays true. An FMU that cannot run here must fail in cosim with one line
naming it and the reason. The table of results goes to target/corpus.md, and README.md
must hold the same table (`COSIM_UPDATE_README=1` writes it there).
"""

from __future__ import annotations

import functools
import os
import re
import tempfile
from pathlib import Path

import pytest

import corpus
from corpus import CORPUS, FMPY, REF_EXACT, REF_TOOL, ROOT, Outcome

# The Reference FMUs' results are their Co-Simulation runs, which integrate with forward Euler
# at a fixed step of their own; a Model Exchange run integrates the same equations with
# CVODE, so it is the exact solution's within the tolerance, and the reference's only where
# no integration error enters.
EULER_REFERENCE = (
    "The reference result is the Reference FMUs' Co-Simulation run, which integrates with "
    "forward Euler at a fixed step of its own; run as Model Exchange, the FMU is integrated "
    "by CVODE at a relative tolerance of 1e-5 instead (in cosim and in fmpy alike, which agree "
    "with each other), so the difference is the Euler method's error, not a host's."
)
FEEDTHROUGH3_FMPY = (
    "fmpy's row for a communication point lags a direct-feedthrough output by one step, as for "
    "the FMI 2.0 Feedthrough: at t = 1 s, where the input file's Int64_input jumps from -2^63 "
    "to 2^63 - 1, fmpy records the output for the input of 0.9 s. And fmpy reads the file's "
    "UInt64_input 2^64 - 1 as a double, whose cast to UInt64 gives 0; cosim reads integer text "
    "exactly (tests/python/test_fmi3_int64.py checks both, row by row)."
)
EARLY_BOUNCING_BALL = (
    "fmpy 0.3.32 cannot read the model description of this early BouncingBall.fmu: "
    "`v_min` is a parameter of constant variability, a combination FMI 2.0 rules out (a "
    "parameter is set from outside, a constant always has its value), and fmpy's "
    "`read_model_description` raises on it with or without validation (it looks the default "
    "`initial` up in a table that has no entry for it)."
)
STAIR_ME_END = (
    "Stair ends the simulation at 9 s with terminateSimulation; fmpy's `simulateME` stops "
    "there without recording the state that event left (counter = 10), which cosim records, "
    "as the reference result does and as both hosts do in Co-Simulation: every row before it "
    "agrees."
)

# Why a comparison of one FMU is beyond its tolerance: {case key (the corpus path, with
# " (me)" for a Model Exchange case): {"reference" | "fmpy" | "cosim": reason}}. "cosim": why
# cosim does not run an FMU that fmpy runs.
REASONS: dict[str, dict[str, str]] = {
    **{key: {"fmpy": FEEDTHROUGH3_FMPY} for key in (
        "reference-fmus/3.0/Feedthrough.fmu",
        "reference-fmus/3.0/Feedthrough.fmu (me)",
    )},
    "cross-check/EDALab-HIFSuite-2017.05/uart.fmu": {
        "fmpy": "fmpy 0.3.32 cannot load uart.fmu: its binary exports none of the FMU-state "
        "functions nor fmi2GetDirectionalDerivative (its capability flags say it has none), and "
        "fmpy binds every FMI 2.0 function when it loads a binary (`_FMU._loadFunctions` in "
        "fmpy/fmi1.py looks each one up and ignores its `requireFunctions` flag), so it stops at "
        "the first missing one, fmi2DeSerializeFMUstate. cosim binds the functions behind a "
        "capability flag as optional.",
    },
    **{key: {"fmpy": EARLY_BOUNCING_BALL} for key in (
        "cross-check/Test-FMUs-0.0.1/BouncingBall.fmu",
        "cross-check/Test-FMUs-0.0.1/BouncingBall.fmu (me)",
    )},
    "reference-fmus/1.0/cs/Feedthrough.fmu": {
        "fmpy": "fmpy's row lags a direct-feedthrough output by one step, as it does for the "
        "FMI 2.0 Feedthrough: the FMI 1.0 branch of its `simulateCS` also applies a point's "
        "inputs at the top of the loop, steps, and records right after the step, so its row for t = 1 s "
        "holds Int32_output = -2147483648, the output for the input of 0.9 s, where cosim's "
        "holds 2147483647, the input file's value at 1 s (tests/python/test_fmi1.py checks "
        "the lag row by row).",
    },
    **{f"reference-fmus/{v}/{m}.fmu (me)": {"reference": EULER_REFERENCE}
       for v in ("1.0/me", "2.0", "3.0") for m in ("BouncingBall", "Dahlquist", "VanDerPol")},
    "reference-fmus/3.0/StateSpace.fmu (me)": {"reference": EULER_REFERENCE},
    **{f"reference-fmus/{v}/Stair.fmu (me)": {"fmpy": STAIR_ME_END}
       for v in ("1.0/me", "2.0", "3.0")},
    "reference-fmus/2.0/Feedthrough.fmu": {
        "fmpy": "fmpy's row for a communication point lags a direct-feedthrough output by one "
        "step: at t = 1 s, where the input file's Int32_input jumps to 2147483647, fmpy records "
        "Int32_output = -2147483648, the output for the input of 0.9 s. fmpy's `simulateCS` "
        "records a row right after the doStep that reaches the point and sets that point's "
        "input only at the top of the next iteration (`input.apply` before `doStep`); cosim "
        "records each row after setting the inputs of that point, so the row holds y(t) for "
        "u(t), as the first row does in both hosts.",
    },
}

README = ROOT / "README.md"
TABLE = ROOT / "target" / "corpus.md"
BEGIN = "<!-- corpus table: generated by tests/python/test_corpus.py, do not edit -->"
END = "<!-- end of corpus table -->"


def absent() -> None:
    message = (
        f"corpus check skipped: no FMU corpus at {os.path.relpath(CORPUS, ROOT)} (the FMI "
        "cross-check and Reference FMUs, beside the checkout)"
    )
    if os.environ.get("CI") == "true":
        pytest.fail(message.replace("skipped", "failed") + "; under CI=true it is required")
    pytest.skip(message)


# Settings for FMUs that carry none (no DefaultExperiment, no `_ref.opt`), from the corpus's
# own notes on how the exporting tool ran them.
DOCUMENTED = {
    # The AMESim fuel rail's own cross-check run: 30 ms at 1 us. Its internal solver makes
    # each simulated millisecond costly, so fmpy's 1 s default would take minutes.
    "cross-check/AMESim-15/fuelrail_cs.fmu": {"StopTime": 0.03, "StepSize": 1e-6},
}

CASES = corpus.discover(documented=DOCUMENTED) if CORPUS.is_dir() else []


@functools.cache
def outcome(key: str) -> Outcome:
    return corpus.evaluate(next(c for c in CASES if c.key == key))


def reason(rel: str, what: str) -> str | None:
    return REASONS.get(rel, {}).get(what)


def check_within(rel: str, what: str, ok: bool, detail: str) -> None:
    """Beyond the tolerance needs a reason; within it, a reason is stale."""
    written = reason(rel, what)
    if not ok and written is None:
        pytest.fail(f"{rel}: {what}: {detail}; fix the host at fault or write the reason in REASONS")
    if ok and written is not None:
        pytest.fail(f"{rel}: {what} agrees now ({detail}): remove its reason from REASONS")


def assert_one_error_line(rel: str, fmu: Path, stderr: str, *needles: str) -> None:
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, f"{rel}: one error line expected, got {stderr!r}"
    assert lines[0].startswith("error: "), f"{rel}: {lines[0]}"
    for needle in (fmu.name, *needles):
        assert needle in lines[0], f"{rel}: {needle!r} not in {lines[0]!r}"
    assert "panicked" not in lines[0], f"{rel}: {lines[0]}"


def fmpy_tolerance(o: Outcome) -> float:
    if o.case.interface == "me":
        return corpus.ME_FMPY_PER_RTOL * o.settings.tolerance
    return FMPY


@pytest.mark.parametrize("rel", [c.key for c in CASES] or [None])
def test_corpus_fmu(rel):
    if rel is None:
        absent()
    o = outcome(rel)
    case = o.case

    if unsupported_version(o):
        # Refused whole, input file or not: the message names the FMU and what it lacks.
        assert_one_error_line(rel, case.fmu, o.ours.stderr)
        return

    if o.refused_input is not None:
        # The whole file, with columns that are no inputs: a column naming a variable that
        # cannot be driven (an output, a parameter) refuses the file before the run, naming
        # one; columns naming no variable at all are ignored with a warning each, as fmpy
        # ignores them.
        given = o.refused_input
        if given.ok:
            for name in o.input_not_inputs:
                assert f"(`{name}`) names no variable" in given.stderr, f"{rel}: {name}: {given.stderr}"
        else:
            assert_one_error_line(rel, case.input_file, given.stderr)
            assert any(n in given.error for n in o.input_not_inputs), given.error

    if not o.ours.ok:
        # A value of the input file cosim cannot set is named with the file, not the FMU.
        named = o.input_used if o.input_used and str(o.input_used) in o.ours.stderr else case.fmu
        assert_one_error_line(rel, named, o.ours.stderr)
        if not o.fmpy.ok:
            return  # cannot run here, in either host: the message says why
        check_within(rel, "cosim", False, f"cosim fails where fmpy runs: {o.ours.error}")
        return

    if o.vs_reference is not None:
        tolerance = REF_EXACT if case.reference_kind == "reference-fmus" else REF_TOOL
        c = o.vs_reference
        check_within(rel, "reference", c.within(tolerance),
                     f"{c.summary()} (tolerance {tolerance:g}); worst: {c.worst}")
    elif case.reference is not None:
        pytest.fail(f"{rel}: the run for the reference comparison failed: {o.ours_for_reference.error}")

    if not o.fmpy.ok:
        check_within(rel, "fmpy", False, f"fmpy fails where cosim runs: {o.fmpy.error}")
    else:
        c = o.vs_fmpy
        tolerance = fmpy_tolerance(o)
        check_within(rel, "fmpy", c.within(tolerance),
                     f"{c.summary()} (tolerance {tolerance:g}); worst: {c.worst}")


# ---------------------------------------------------------------------------------------
# The table


def _seconds(x: float) -> str:
    return f"{x:g}"


def unsupported_version(o: Outcome) -> bool:
    v = o.case.fmi_version
    if o.ours.ok or not v:
        return False
    return v != "2.0" and f'"{v}"' in o.ours.error


def result_cell(o: Outcome) -> str:
    if not o.ours.ok:
        if unsupported_version(o):
            v = o.case.fmi_version
            return f"FMI {v}: not supported yet" if v.startswith("3.") else f"FMI {v}: not supported"
        if o.input_used is not None and str(o.input_used) in o.ours.error:
            return "refuses its input file: " + o.ours.error.replace(str(o.input_used), o.input_used.name).removeprefix("error: ")
        return "cannot run here: " + corpus.cannot_run_reason(o.ours.error, o.case.fmu)
    s = o.settings
    last = o.ours.table.times[-1]
    text = f"runs, {_seconds(s.start)} to {_seconds(last)} s at h = {_seconds(s.step)}"
    if s.output_interval != s.step:
        text += f", a row every {_seconds(s.output_interval)} s"
    if abs(last - s.stop) > 1e-9 * max(1.0, abs(s.stop)):
        text += f" (the FMU ends the run; stop {_seconds(s.stop)})"
    if o.input_used is not None:
        text += ", with its input file"
        if o.input_not_inputs:
            text += f" less {len(o.input_not_inputs)} columns that are not its inputs"
    if o.strict_error:
        text += ", with --lenient"
    return text


def comparison_cell(o: Outcome, what: str, notes: list[str]) -> str:
    c = o.vs_reference if what == "reference" else o.vs_fmpy
    if what == "reference" and o.case.reference is None:
        cell = "no reference"
    elif what == "fmpy" and o.fmpy is not None and not o.fmpy.ok:
        cell = "fmpy fails" if o.ours.ok else "fmpy fails too"
    elif c is None:
        cell = "-"
    else:
        cell = c.summary()
    written = reason(o.case.key, what)
    if written is None and what == "fmpy" and not o.ours.ok and o.fmpy.ok:
        written = reason(o.case.key, "cosim")
    if written is not None:
        # One note for a reason several FMUs share.
        if written not in notes:
            notes.append(written)
        cell += f" (note {notes.index(written) + 1})"
    return cell


def render(outcomes: list[Outcome]) -> str:
    notes: list[str] = []
    lines = [
        "| FMU | tool | interface | result | vs reference | vs fmpy |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for o in outcomes:
        interface = "Model Exchange" if o.case.interface == "me" else "Co-Simulation"
        lines.append(
            f"| {o.case.fmu.name} | {o.case.tool} | {interface} | {result_cell(o)} | "
            f"{comparison_cell(o, 'reference', notes)} | {comparison_cell(o, 'fmpy', notes)} |"
        )
    lines += [""] + [f"{i}. {n}" for i, n in enumerate(notes, 1)]
    return "\n".join(lines).rstrip() + "\n"


def readme_table(text: str) -> str:
    m = re.search(re.escape(BEGIN) + r"\n(.*?)" + re.escape(END), text, re.S)
    assert m, f"README.md has no corpus table between {BEGIN!r} and {END!r}"
    return m.group(1)


def test_corpus_table_is_in_the_readme():
    if not CASES:
        absent()
    table = render([outcome(c.key) for c in CASES])
    TABLE.write_text(table)
    for local in (str(CORPUS), str(ROOT), tempfile.gettempdir() + "/"):
        assert local not in table, f"the table names a path of this machine ({local}):\n{table}"
    text = README.read_text()
    if os.environ.get("COSIM_UPDATE_README") == "1":
        old = readme_table(text)
        README.write_text(text.replace(BEGIN + "\n" + old + END, BEGIN + "\n" + table + END))
        return
    assert readme_table(text) == table, (
        "README.md's corpus table differs from this run's (target/corpus.md); regenerate it "
        "with COSIM_UPDATE_README=1"
    )
