"""Needs the third-party FMU corpus beside the checkout (`../shared/fmus`, or COSIM_CORPUS) for
its FMUs; skipped when it is absent, failed then under CI=true. Our own FMUs
(`cargo xtask fmus`) are checked either way.

`cosim validate` against fmpy 0.3.32's `validate_fmu` on every FMU of the corpus and of
`target/fmu`: every FMU fmpy finds problems in, cosim finds problems in too, and each of fmpy's
problems has its counterpart among cosim's lines (the same rule broken, the same variables
named); where fmpy finds none, cosim finds none. The deliberate differences are in how the
problems are counted and what more cosim checks, never in a verdict:

- cosim writes one line per output missing from ModelStructure/Outputs, fmpy one line for all
  (EDALab's uart: fmpy "2 problems were found", cosim 11);
- fmpy stops reading a description at an illegal causality/variability combination, cosim goes
  on (the early Reference FMU BouncingBall: cosim also finds its InitialUnknowns wrong);
- cosim also checks the binaries (one per platform folder, exporting the functions the
  interface needs, read from the ELF dynamic symbol table), which fmpy does not; no FMU here
  breaks those rules.
"""

from __future__ import annotations

import os
import re
import subprocess
from pathlib import Path

import pytest
from fmpy.validation import validate_fmu

from binaries import cosim_binary
from conftest import FMU_DIR, ROOT

CORPUS = Path(os.environ.get("COSIM_CORPUS", ROOT.parent / "shared" / "fmus"))


def corpus_fmus() -> list[Path]:
    fmus = sorted(CORPUS.rglob("*.fmu")) if CORPUS.is_dir() else []
    return fmus


def own_fmus() -> list[Path]:
    return sorted(FMU_DIR.rglob("*.fmu"))


def cosim_validate(path: Path) -> tuple[int, list[str]]:
    """The exit status and the problem lines, after checking the count that ends them."""
    done = subprocess.run([str(cosim_binary()), "validate", str(path)], capture_output=True,
                          text=True)
    lines = done.stdout.splitlines()
    assert lines, done.stderr
    *problems, count = lines
    expected = {0: "No problems found", 1: "1 problem was found"}.get(
        len(problems), f"{len(problems)} problems were found")
    assert count == expected, done.stdout
    return done.returncode, problems


# Each of fmpy's messages (a pattern over it) and what cosim's line for the same rule says; a
# function of the match gives the texts cosim's lines must hold.
COUNTERPARTS = [
    (r'ModelStructure/Outputs must have exactly one entry',
     lambda m: ["ModelStructure/Outputs"]),
    (r'ModelStructure/InitialUnknowns does not contain the expected set of variables\. '
     r'Expected \{(.*)\} but was \{(.*)\}\.',
     lambda m: ["ModelStructure/InitialUnknowns"] + [
         f'"{name}"' for name in
         set(filter(None, m.group(1).split(", "))) ^ set(filter(None, m.group(2).split(", ")))]),
    (r'Variable "(.+)" \(line \d+\) has an illegal combination of causality="(\w+)" and '
     r'variability="(\w+)"',
     lambda m: [f'variable "{m.group(1)}": causality="{m.group(2)}" with '
                f'variability="{m.group(3)}" is not allowed']),
    (r'The combination causality="(\w+)" and variability="(\w+)" in variable "(.+)" \(line',
     lambda m: [f'variable "{m.group(3)}": causality="{m.group(1)}" with '
                f'variability="{m.group(2)}" is not allowed']),
    (r'The variable "(.+)" \(line \d+\) has initial="calculated" but provides a start value',
     lambda m: [f'variable "{m.group(1)}" (initial="calculated") must not have a start value']),
    (r'The variable "(.+)" \(line \d+\) is of type (\w+) and must have variability != '
     r'"continuous"',
     lambda m: [f'variable "{m.group(1)}" is {m.group(2)} and cannot have '
                f'variability="continuous"']),
    (r'Variable "(.+)" \(line \d+\) has no start value',
     lambda m: [f'variable "{m.group(1)}" (', "needs a start value"]),
    (r'The variable name "(.+)" \(line \d+\) is not unique',
     lambda m: [f'variable name "{m.group(1)}" is used twice']),
    (r'The unit "(.+)" of variable "(.+)" \(line \d+\) is not defined',
     lambda m: [f'variable "{m.group(2)}" uses unit "{m.group(1)}"']),
]


def counterpart(problem: str) -> list[str]:
    for pattern, texts in COUNTERPARTS:
        match = re.search(pattern, problem)
        if match:
            return texts(match)
    pytest.fail(f"fmpy says {problem!r}, which this test does not know cosim's words for")


def check(path: Path) -> None:
    theirs = validate_fmu(str(path))
    code, ours = cosim_validate(path)
    shown = os.path.relpath(path, ROOT)
    if not theirs:
        assert code == 0 and not ours, f"{shown}: fmpy finds no problem, cosim finds {ours}"
        return
    assert code == 1, f"{shown}: fmpy finds {theirs}, cosim none"
    for problem in theirs:
        texts = counterpart(problem)
        assert any(all(t in line for t in texts) for line in ours), \
            f"{shown}: fmpy says {problem!r}; no line of cosim's holds {texts}: {ours}"


@pytest.mark.parametrize("path", own_fmus(), ids=lambda p: str(p.relative_to(FMU_DIR)))
def test_our_fmus_agree_with_fmpy(path: Path) -> None:
    check(path)


def test_the_corpus_agrees_with_fmpy() -> None:
    fmus = corpus_fmus()
    if not fmus:
        message = f"the third-party FMU corpus is not at {CORPUS}"
        if os.environ.get("CI") == "true":
            pytest.fail(message + "; under CI=true it is required")
        pytest.skip(message)
    for path in fmus:
        check(path)


def test_uart_is_counted_per_output():
    """The corpus's README says fmpy finds 2 problems in EDALab's uart; cosim names each
    output missing from ModelStructure/Outputs on a line of its own."""
    uart = CORPUS / "cross-check" / "EDALab-HIFSuite-2017.05" / "uart.fmu"
    if not uart.exists():
        if os.environ.get("CI") == "true":
            pytest.fail(f"{uart} is missing; under CI=true the corpus is required")
        pytest.skip(f"{uart} is not in the corpus")
    assert len(validate_fmu(str(uart))) == 2
    code, ours = cosim_validate(uart)
    missing = [line for line in ours if "is missing from ModelStructure/Outputs" in line]
    # docs/semantics.md ("Validating an FMU or a system") gives these counts: 2 and 11.
    assert code == 1 and len(missing) == 10 and len(ours) == 11, ours


def test_the_python_module_gives_the_command_lines_problems(tmp_path):
    """`cosim.validate` returns exactly the lines `cosim validate` writes before its count,
    for an FMU with problems (ours, its description broken here) and for one without."""
    import zipfile
    cosim = pytest.importorskip("cosim")
    plant = FMU_DIR / "TwoLinkArm.fmu"
    assert cosim.validate(plant) == []
    broken = tmp_path / "Broken.fmu"
    with zipfile.ZipFile(plant) as source, zipfile.ZipFile(broken, "w") as target:
        for item in source.infolist():
            data = source.read(item)
            if item.filename == "modelDescription.xml":
                text = data.decode()
                edited = text.replace('unit="rad"', 'unit="radians"', 1).replace(
                    'stopTime="10.0"', 'stopTime="-1.0"', 1)
                assert edited.count("radians") == 1 and "-1.0" in edited
                data = edited.encode()
            target.writestr(item, data)
    problems = cosim.validate(broken)
    code, lines = cosim_validate(broken)
    assert code == 1 and problems == lines and len(problems) == 2, problems
    assert any('uses unit "radians"' in p for p in problems)
    with pytest.raises(cosim.Error, match="Missing.fmu: no such file or directory"):
        cosim.validate(tmp_path / "Missing.fmu")


def test_an_fmi1_model_exchange_binary_is_checked_for_its_functions(tmp_path):
    """An FMI 1.0 Model Exchange binary must export the functions cosim's integration calls,
    each prefixed with the modelIdentifier: Dahlquist with BouncingBall's library in its
    place is one problem naming every function it lacks."""
    import zipfile
    me = CORPUS / "reference-fmus" / "1.0" / "me"
    if not (me / "Dahlquist.fmu").is_file():
        message = f"the FMI 1.0 Reference FMUs are not in the corpus ({os.path.relpath(me, ROOT)})"
        if os.environ.get("CI") == "true":
            pytest.fail(message + "; under CI=true it is required")
        pytest.skip(message)
    assert cosim_validate(me / "Dahlquist.fmu") == (0, [])
    broken = tmp_path / "Dahlquist.fmu"
    with zipfile.ZipFile(me / "Dahlquist.fmu") as source, \
            zipfile.ZipFile(me / "BouncingBall.fmu") as other, \
            zipfile.ZipFile(broken, "w") as target:
        for item in source.infolist():
            data = source.read(item)
            if item.filename == "binaries/linux64/Dahlquist.so":
                data = other.read("binaries/linux64/BouncingBall.so")
            target.writestr(item, data)
    code, problems = cosim_validate(broken)
    assert code == 1 and len(problems) == 1, problems
    for function in ["Dahlquist_fmiInstantiateModel", "Dahlquist_fmiGetDerivatives",
                     "Dahlquist_fmiEventUpdate"]:
        assert function in problems[0], problems[0]
    assert "FMI 1.0 ModelExchange" in problems[0]


def test_a_name_the_schema_does_not_know_is_a_problem_as_for_fmpy(tmp_path):
    """A misspelled attribute is read as absent (the variable silently becomes a local) and an
    element in the wrong place is skipped: fmpy's schema check finds both, and so does cosim,
    naming the attribute and the variable, or the element and where it stands."""
    import zipfile
    plant = FMU_DIR / "TwoLinkArm.fmu"
    broken = tmp_path / "Misspelled.fmu"
    with zipfile.ZipFile(plant) as source, zipfile.ZipFile(broken, "w") as target:
        for item in source.infolist():
            data = source.read(item)
            if item.filename == "modelDescription.xml":
                text = data.decode()
                edited = text.replace(' causality="output"', ' causalty="output"', 1).replace(
                    "<ModelStructure>", "<ModelStructure>\n    <Derivative index=\"1\"/>", 1)
                assert edited.count("causalty") == 1 and "<Derivative " in edited
                data = edited.encode()
            target.writestr(item, data)
    fmpy_problems = validate_fmu(str(broken))
    assert any("causalty" in p for p in fmpy_problems), fmpy_problems
    assert any("Derivative" in p for p in fmpy_problems), fmpy_problems
    code, ours = cosim_validate(broken)
    assert code == 1
    assert any(re.search(r"attribute `causalty` is not allowed on <ScalarVariable> `\w+`", p)
               for p in ours), ours
    assert any("element <Derivative> is not allowed in <ModelStructure>" in p for p in ours), ours
