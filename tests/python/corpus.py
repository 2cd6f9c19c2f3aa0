"""The corpus check's machinery: find every FMU of a third-party corpus, work out how its own
files say it is to be run, run it with `cosim run` and with fmpy's `simulate_fmu`, and compare
the results with each other and with the corpus's reference result.

The corpus is the folder `../shared/fmus` beside the repository (`COSIM_CORPUS` overrides
it). Two layouts are understood, wherever they appear under it:

- fmi-cross-check: `<Model>.fmu` with, beside it, `<Model>_ref.csv` (the exporting tool's
  result, made with the input file), `<Model>_in.csv` (the input) and `<Model>_ref.opt`
  (`StartTime`, `StopTime`, `StepSize`, `RelTol`, one `key,value` a line);
- Reference FMUs: `<version>/<Model>.fmu` (`1.0/<cs|me>/<Model>.fmu` for FMI 1.0) and
  `results/<Model>/` beside the version folder, holding
  `fmi-ls-ref.xml` (which names the result file), `<Model>_out.csv` (the output of the
  model's default experiment, so made without an input) and `<Model>_in.csv`.

Settings, first found wins: start and stop from the `.opt` (or the `documented` settings
test_corpus.py gives an FMU that carries none), the DefaultExperiment, the
reference's first and last time, else 0 and start + 1 (fmpy's defaults); the step from
the `.opt`, the DefaultExperiment, the reference's time grid, else fmpy's `auto_interval`;
the output interval is the reference's grid where it is a whole number of steps, else every
step; the relative tolerance from a positive `RelTol`, else the DefaultExperiment's (both
hosts default to it). fmpy's Co-Simulation loop steps once per output interval, so fmpy runs
at the step and its rows on our output grid are compared.

An FMU that offers Model Exchange (a `<ModelExchange>` element; in FMI 1.0, no
`Implementation` element) is a second case, run as Model Exchange by both hosts
(`cosim run --interface-type me`, fmpy's `simulate_fmu(fmi_type='ModelExchange',
solver='CVode', record_events=False)`) with the same settings, and the relative tolerance
of both solvers given explicitly: the one above, else 1e-5 (both hosts' default). An FMI 1.0
FMU offers one interface only, so an FMI 1.0 Model Exchange FMU has no Co-Simulation case.

Run as a script (`python corpus.py fmpy SPEC.json`) it is the fmpy side, in a child
process so that an FMU that crashes or hangs takes down only that process.
"""

from __future__ import annotations

import bisect
import csv
import json
import math
import os
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass, field, replace
from pathlib import Path

from binaries import cosim_binary

ROOT = Path(__file__).resolve().parents[2]
CORPUS = Path(os.environ.get("COSIM_CORPUS", ROOT.parent / "shared" / "fmus"))
PYTHON = sys.executable
# Generous: the slowest FMU of the corpus (1.26 million steps) takes about a minute in fmpy.
TIMEOUT_S = 300

# The agreement asked for: bit for bit with the Reference FMUs' own results (their
# binaries, their default experiment: the same arithmetic in the same order), 1e-9 with
# the results a tool made of its own FMU (the same code stepped by the tool's own master,
# whose results are printed to 17 digits), and 1e-12 with fmpy (the same binary, the same
# communication points: anything above rounding is a difference of the hosts).
REF_EXACT = 0.0
REF_TOOL = 1e-9
FMPY = 1e-12
# Model Exchange: both hosts run CVODE at the same relative tolerance, but cosim stops it at
# every communication point where fmpy steps past and interpolates, so their step sequences
# differ and each result carries its own global error: a local error within the tolerance at
# each of some hundreds of steps and restarts at events adds up to about 100 times it,
# relative to the size of the variable (tests/python/test_model_exchange_host.py checks the
# same bound against a reference at 1e-10). A missed or late event, or a tolerance that
# does not reach the solver, is 1e-2 and more.
ME_TOLERANCE = 1e-5
ME_FMPY_PER_RTOL = 100.0


# ---------------------------------------------------------------------------------------
# Tables


@dataclass
class Table:
    """A results table: the header, and per row the time and the cells as text."""

    names: list[str]
    times: list[float]
    time_texts: list[str]
    cells: list[list[str]]

    @staticmethod
    def read(path: Path) -> "Table":
        with open(path, newline="") as f:
            rows = list(csv.reader(f))
        names = [n.strip() for n in rows[0]]
        body = [r for r in rows[1:] if r]
        return Table(
            names=names,
            times=[float(r[0]) for r in body],
            time_texts=[r[0].strip() for r in body],
            cells=[[c.strip() for c in r] for r in body],
        )

    def column(self, name: str) -> list[str]:
        i = self.names.index(name)
        return [row[i] for row in self.cells]


def value(text: str):
    """A cell as a number where it is one (Booleans as 0/1), an array (space-separated
    numbers, as the Reference FMUs write them) as a tuple, else the text itself."""
    low = text.lower()
    if low in ("true", "false"):
        return float(low == "true")
    try:
        if " " in text.strip():
            return tuple(float(x) for x in text.split())
        return float(text)
    except ValueError:
        return text


def _numbers(v) -> list[float] | None:
    if isinstance(v, float):
        return [v]
    if isinstance(v, tuple):
        return list(v)
    return None


def _difference(x: float, y: float) -> float:
    if x == y or (math.isnan(x) and math.isnan(y)):
        return 0.0
    d = abs(x - y)
    return d if math.isfinite(d) else math.inf


@dataclass
class Comparison:
    deviation: float = 0.0
    bit_identical: bool = True
    columns: list[str] = field(default_factory=list)
    rows: int = 0
    worst: str = ""
    problems: list[str] = field(default_factory=list)

    def summary(self) -> str:
        if self.problems:
            return "; ".join(self.problems)
        if self.bit_identical:
            return "bit-identical"
        return f"{self.deviation:.1e}"

    def within(self, tolerance: float) -> bool:
        return not self.problems and (self.bit_identical or self.deviation <= tolerance)


ELEMENT = re.compile(r"(.*)\[\d+(?:,\d+)*\]")


def joined_arrays(t: Table) -> Table:
    """FMI 3.0 arrays: cosim writes a column per element (`y[1]`, `A[1,2]`, row-major); the
    Reference FMUs' results and fmpy one cell of space-separated values in the same order.
    This is `t` with a column per array, its elements so joined, added."""
    groups: dict[str, list[int]] = {}
    for i, n in enumerate(t.names):
        m = ELEMENT.fullmatch(n)
        if i > 0 and m:
            groups.setdefault(m.group(1), []).append(i)
    extra = [(base, columns) for base, columns in groups.items() if base not in t.names]
    if not extra:
        return t
    return Table(
        names=t.names + [base for base, _ in extra],
        times=t.times,
        time_texts=t.time_texts,
        cells=[row + [" ".join(row[i] for i in columns) for _, columns in extra] for row in t.cells],
    )


def array_names(names: list[str]) -> list[str]:
    """Our column names with the elements of each array as the array's one name, in order."""
    out: list[str] = []
    for n in names:
        m = ELEMENT.fullmatch(n)
        base = m.group(1) if m else n
        if base not in out:
            out.append(base)
    return out


def compare(ours: Table, prefix: str, theirs: Table, at_ours: bool = False) -> Comparison:
    """Compares the columns both tables have (`ours` names them `prefix` + name). By
    default at every row of `theirs`, a reference, matched to the row of ours whose time,
    printed with as many significant digits as the reference's, reads as the same number;
    `at_ours`, at every row of ours, matched to the row of `theirs` at the same time (another
    host on the same grid)."""
    c = Comparison()
    ours = joined_arrays(ours)
    ours_by_name = {n[len(prefix):]: i for i, n in enumerate(ours.names) if n.startswith(prefix)}
    pairs = [(ours_by_name[n], j, n) for j, n in enumerate(theirs.names) if j > 0 and n in ours_by_name]
    c.columns = [n for _, _, n in pairs]
    if len(ours.names) == 1:
        c.problems.append("cosim recorded no variable")
        return c
    if not pairs:
        c.problems.append("no column in common")
        return c
    missing = []
    if at_ours:
        index = {t: j for j, t in enumerate(theirs.times)}
        matches = [(k, index.get(t), text) for k, (t, text) in enumerate(zip(ours.times, ours.time_texts))]
    else:
        index = {t: k for k, t in enumerate(ours.times)}
        matches = [
            (index[t] if t in index else _printed_match(ours.times, t, text), j, text)
            for j, (t, text) in enumerate(zip(theirs.times, theirs.time_texts))
        ]
    # Per column: the largest difference, relative to the largest magnitude the column
    # reaches in either table (as the cross-check compares signals), so that a value
    # crossing zero does not turn a rounding difference into a large relative one.
    largest = {name: 0.0 for _, _, name in pairs}
    scale = {name: 0.0 for _, _, name in pairs}
    where = {}
    for k, j, text in matches:
        if k is None or j is None:
            missing.append(text)
            continue
        c.rows += 1
        for i_ours, i_theirs, name in pairs:
            a_text, b_text = ours.cells[k][i_ours], theirs.cells[j][i_theirs]
            a, b = value(a_text), value(b_text)
            if not _same_bits(a, b):
                c.bit_identical = False
            xs, ys = _numbers(a), _numbers(b)
            if xs is None or ys is None or len(xs) != len(ys):
                d = 0.0 if a == b else math.inf  # texts, or a text against a number
                magnitude = 0.0
            else:
                d = max((_difference(x, y) for x, y in zip(xs, ys)), default=0.0)
                magnitude = max((abs(v) for v in xs + ys if math.isfinite(v)), default=0.0)
            scale[name] = max(scale[name], magnitude)
            if d > largest[name]:
                largest[name] = d
                where[name] = f"{name} at t = {text}: {a_text} (cosim) vs {b_text}"
    for name, d in largest.items():
        if d > 0:
            r = d / scale[name] if math.isfinite(d) and scale[name] > 0 else math.inf
            if r > c.deviation or not c.worst:
                c.deviation, c.worst = r, where[name]
    if missing:
        whose = "our" if at_ours else "its"
        c.problems.append(f"{len(missing)} of {whose} rows have no counterpart (first at t = {missing[0]})")
    return c


def _same_bits(a, b) -> bool:
    if isinstance(a, tuple) and isinstance(b, tuple):
        return len(a) == len(b) and all(_same_bits(x, y) for x, y in zip(a, b))
    if isinstance(a, float) and isinstance(b, float):
        if math.isnan(a) or math.isnan(b):
            return math.isnan(a) and math.isnan(b)
        return a == b and math.copysign(1.0, a) == math.copysign(1.0, b)
    return a == b


def _printed_match(times: list[float], t: float, text: str) -> int | None:
    """The row whose time, printed with as many significant digits as `text`, reads as the
    same number: the reference's last row, the stop time, may be rounded (12.5664 for
    12.5663706143592). Times are increasing."""
    digits = len(re.sub(r"[^0-9]", "", re.split("[eE]", text)[0]).lstrip("0")) or 1
    i = bisect.bisect_left(times, t)
    near = sorted((k for k in (i - 1, i) if 0 <= k < len(times)), key=lambda k: abs(times[k] - t))
    for k in near:
        if float(f"{times[k]:.{digits}g}") == float(text):
            return k
    return None


# ---------------------------------------------------------------------------------------
# The corpus and each FMU's settings


@dataclass
class Case:
    fmu: Path
    rel: str
    tool: str
    fmi_version: str = ""
    model_name: str = ""
    description_error: str = ""
    inputs: set[str] = field(default_factory=set)
    reference: Path | None = None
    reference_kind: str = ""  # "tool" (fmi-cross-check) or "reference-fmus"
    input_file: Path | None = None
    options: dict[str, float] = field(default_factory=dict)
    default_experiment: dict[str, float] = field(default_factory=dict)
    can_handle_variable_step: bool = False
    offers_cs: bool = False
    offers_me: bool = False
    # The interface this case runs: "cs" (Co-Simulation) or "me" (Model Exchange).
    interface: str = "cs"

    @property
    def key(self) -> str:
        """The case's name in REASONS and test ids: the path, with ` (me)` for the Model
        Exchange case of an FMU."""
        return self.rel if self.interface == "cs" else f"{self.rel} (me)"


def discover(corpus: Path = CORPUS, documented: dict[str, dict[str, float]] | None = None) -> list[Case]:
    """Every FMU under `corpus`, sorted by path. `documented` gives `.opt`-style settings for
    FMUs whose files do not carry them (by path relative to the corpus); a `_ref.opt`
    beside the FMU wins over them."""
    cases = []
    for fmu in sorted(corpus.rglob("*.fmu")):
        rel = fmu.relative_to(corpus).as_posix()
        case = Case(fmu=fmu, rel=rel, tool=fmu.parent.relative_to(corpus).as_posix())
        case.options.update((documented or {}).get(rel, {}))
        _describe(case)
        _find_files(case, corpus)
        # A description that cannot be read offers nothing, and is a Co-Simulation row
        # saying why.
        if case.offers_cs or not case.offers_me:
            cases.append(case)
        if case.offers_me:
            cases.append(replace(case, interface="me", options=dict(case.options)))
    return cases


def _describe(case: Case) -> None:
    """What the settings need from the model description, read directly (not through fmpy,
    which refuses some descriptions outright, and whose verdict is one of the things
    compared)."""
    try:
        with zipfile.ZipFile(case.fmu) as z:
            root = ET.fromstring(z.read("modelDescription.xml"))
    except Exception as e:  # an unreadable archive or XML is a row, not a crash
        case.description_error = one_line(str(e))
        return
    case.fmi_version = root.get("fmiVersion", "")
    case.model_name = root.get("modelName", "")
    variables = root.find("ModelVariables")
    for v in variables if variables is not None else []:
        if v.get("causality") == "input" and v.get("name"):
            case.inputs.add(v.get("name"))
    de = root.find("DefaultExperiment")
    if de is not None:
        for key in ("startTime", "stopTime", "stepSize", "tolerance"):
            try:
                case.default_experiment[key] = float(de.get(key))
            except (TypeError, ValueError):
                pass
    cs = root.find("CoSimulation")
    if cs is not None:
        case.can_handle_variable_step = cs.get("canHandleVariableCommunicationStepSize") == "true"
    if case.fmi_version.startswith("1."):
        # FMI 1.0 names the interface by the Implementation element: one or the other.
        case.offers_cs = root.find("Implementation") is not None
        case.offers_me = not case.offers_cs
    else:
        case.offers_cs = cs is not None
        case.offers_me = root.find("ModelExchange") is not None


def _find_files(case: Case, corpus: Path) -> None:
    stem = case.fmu.stem
    beside = case.fmu.parent
    if (beside / f"{stem}_ref.csv").is_file():
        case.reference, case.reference_kind = beside / f"{stem}_ref.csv", "tool"
    if (beside / f"{stem}_in.csv").is_file():
        case.input_file = beside / f"{stem}_in.csv"
    opt = beside / f"{stem}_ref.opt"
    if opt.is_file():
        for line in opt.read_text().splitlines():
            key, _, text = line.partition(",")
            try:
                case.options[key.strip()] = float(text)
            except ValueError:
                pass
    # The Reference FMUs' layout: results/<Model>/ beside the version folder, which for
    # the FMI 1.0 builds is one level deeper (1.0/cs, 1.0/me: the commit they come from
    # has no results of its own, and the README says to compare with these).
    results = beside.parent / "results" / stem
    if not results.is_dir() and beside.parent.name == "1.0":
        results = beside.parent.parent / "results" / stem
    if results.is_dir() and _under(results, corpus):
        result = results / f"{stem}_out.csv"
        manifest = results / "fmi-ls-ref.xml"
        if manifest.is_file():
            for related in ET.parse(manifest).getroot().iter("Related"):
                if related.get("role") == "result" and related.get("source"):
                    result = results / related.get("source")
        if case.reference is None and result.is_file():
            case.reference, case.reference_kind = result, "reference-fmus"
        if case.input_file is None and (results / f"{stem}_in.csv").is_file():
            case.input_file = results / f"{stem}_in.csv"


def _under(path: Path, root: Path) -> bool:
    try:
        path.resolve().relative_to(root.resolve())
        return True
    except ValueError:
        return False


def auto_interval(t: float) -> float:
    from fmpy.util import auto_interval as fmpy_auto_interval

    return float(fmpy_auto_interval(t))


def reference_grid(reference: Table) -> float | None:
    """The spacing of the reference's time grid (its first interval, to 12 digits)."""
    if len(reference.times) < 2:
        return None
    spacing = reference.times[1] - reference.times[0]
    return float(f"{spacing:.12g}") if spacing > 0 else None


@dataclass
class Settings:
    start: float
    stop: float
    step: float
    output_interval: float
    tolerance: float | None
    # Where each came from, for the table's notes.
    sources: dict[str, str]


def settings(case: Case, reference: Table | None) -> Settings:
    opt, de = case.options, case.default_experiment
    sources = {}

    def pick(name, candidates):
        for source, v in candidates:
            if v is not None:
                sources[name] = source
                return v
        raise AssertionError(f"no {name}")

    ref_times = reference.times if reference is not None and reference.times else None
    grid = reference_grid(reference) if reference is not None else None
    start = pick("start", [(".opt", opt.get("StartTime")), ("DefaultExperiment", de.get("startTime")),
                           ("reference", ref_times[0] if ref_times else None), ("fmpy's default", 0.0)])
    stop = pick("stop", [(".opt", opt.get("StopTime")), ("DefaultExperiment", de.get("stopTime")),
                         ("reference", ref_times[-1] if ref_times else None),
                         ("fmpy's default", start + 1.0)])
    step = pick("step", [(".opt", opt.get("StepSize") or None), ("DefaultExperiment", de.get("stepSize")),
                         ("reference grid", grid), ("fmpy's auto_interval", auto_interval(stop - start))])
    interval = step
    if grid is not None and grid >= step:
        ratio = grid / step
        if abs(ratio - round(ratio)) <= 1e-9 * ratio:
            interval = round(ratio) * step
            sources["output interval"] = "reference grid"
    tolerance = opt.get("RelTol") if opt.get("RelTol", 0.0) > 0 else None
    if tolerance is not None:
        sources["tolerance"] = ".opt"
    elif case.interface == "me":
        tolerance = pick("tolerance", [("DefaultExperiment", de.get("tolerance")),
                                       ("both hosts' default", ME_TOLERANCE)])
    return Settings(start, stop, step, interval, tolerance, sources)


# ---------------------------------------------------------------------------------------
# Running


@dataclass
class Run:
    ok: bool
    table: Table | None = None
    error: str = ""
    stderr: str = ""
    lenient: bool = False


def one_line(text: str) -> str:
    return " ".join(text.split())


def run_cosim(case: Case, s: Settings, out: Path, input_file: Path | None,
              extra: tuple[str, ...] = ()) -> Run:
    args = [str(cosim_binary()), "run", str(case.fmu), "--start", repr(s.start),
            "--stop", repr(s.stop), "--step", repr(s.step), "--out", str(out)]
    if case.interface == "me":
        args += ["--interface-type", "me"]
    if s.output_interval != s.step:
        args += ["--output-interval", repr(s.output_interval)]
    if s.tolerance is not None:
        args += ["--tolerance", repr(s.tolerance)]
    if input_file is not None:
        args += ["--input", str(input_file)]
    args += list(extra)
    try:
        done = subprocess.run(args, capture_output=True, text=True, timeout=TIMEOUT_S)
    except subprocess.TimeoutExpired:
        return Run(ok=False, error=f"timed out after {TIMEOUT_S} s")
    if done.returncode != 0:
        return Run(ok=False, error=done.stderr.strip(), stderr=done.stderr)
    return Run(ok=True, table=Table.read(out), stderr=done.stderr, lenient="--lenient" in extra)


def run_fmpy(case: Case, s: Settings, out: Path, input_file: Path | None,
             outputs: list[str] | None, validate: bool) -> Run:
    spec = {
        "fmu": str(case.fmu), "start": s.start, "stop": s.stop, "step": s.step,
        "tolerance": s.tolerance, "input": str(input_file) if input_file else None,
        "outputs": outputs, "validate": validate, "out": str(out),
        "model_exchange": case.interface == "me",
    }
    spec_path = out.with_suffix(".json")
    spec_path.write_text(json.dumps(spec))
    try:
        done = subprocess.run([PYTHON, __file__, "fmpy", str(spec_path)], capture_output=True,
                              text=True, timeout=TIMEOUT_S)
    except subprocess.TimeoutExpired:
        return Run(ok=False, error=f"timed out after {TIMEOUT_S} s")
    if done.returncode != 0:
        lines = [l for l in done.stderr.strip().splitlines() if l.strip()]
        return Run(ok=False, error=lines[-1] if lines else f"exit status {done.returncode}",
                   stderr=done.stderr)
    return Run(ok=True, table=Table.read(out), stderr=done.stderr)


def restricted_input(input_file: Path, inputs: set[str], directory: Path) -> tuple[Path | None, list[str]]:
    """The input file's columns that are inputs of the FMU, as a new file (None if there are
    none), and the names of the other columns."""
    with open(input_file, newline="") as f:
        rows = list(csv.reader(f))
    names = [n.strip() for n in rows[0]]
    keep = [0] + [i for i, n in enumerate(names) if i > 0 and n in inputs]
    others = [n for i, n in enumerate(names) if i > 0 and n not in inputs]
    if not others:
        return input_file, []
    if len(keep) == 1:
        return None, others
    path = directory / f"{input_file.stem}_inputs_only.csv"
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        for row in rows:
            if row:
                w.writerow([row[i] for i in keep])
    return path, others


# ---------------------------------------------------------------------------------------
# One FMU, end to end


@dataclass
class Outcome:
    case: Case
    settings: Settings | None = None
    ours: Run | None = None
    ours_for_reference: Run | None = None
    fmpy: Run | None = None
    fmpy_unvalidated: bool = False
    strict_error: str = ""  # cosim's refusal without --lenient, where --lenient ran it
    refused_input: Run | None = None  # cosim given an input file with columns that are no inputs
    input_not_inputs: list[str] = field(default_factory=list)
    input_used: Path | None = None
    vs_reference: Comparison | None = None
    vs_fmpy: Comparison | None = None

    @property
    def prefix(self) -> str:
        # A single FMU's columns are its bare variable names, as fmpy writes them.
        return ""


def work_dir(case: Case) -> Path:
    """Where a case's files go: under target/, kept for a look. Each run writes the same
    names again and reads only what it has just written (a failed run's results are never
    read), so nothing is deleted."""
    d = ROOT / "target" / "corpus" / re.sub(r"[^A-Za-z0-9_.-]+", "_", case.key)
    d.mkdir(parents=True, exist_ok=True)
    return d


def evaluate(case: Case) -> Outcome:
    o = Outcome(case)
    d = work_dir(case)
    reference = Table.read(case.reference) if case.reference else None
    o.settings = s = settings(case, reference)

    # An input file whose columns are not all inputs of this FMU (the Reference FMUs share
    # one between their FMI 2.0 and 3.0 versions): cosim must refuse it whole; both hosts
    # then get the columns that are inputs.
    if case.input_file is not None:
        o.input_used, o.input_not_inputs = restricted_input(case.input_file, case.inputs, d)
        if o.input_not_inputs and not case.description_error:
            o.refused_input = run_cosim(case, s, d / "refused.csv", case.input_file)

    o.ours = run_cosim(case, s, d / "cosim.csv", o.input_used)
    extra: tuple[str, ...] = ()
    if not o.ours.ok and not o.ours.error.startswith("timed out"):
        lenient = run_cosim(case, s, d / "cosim.csv", o.input_used, ("--lenient",))
        if lenient.ok:
            o.strict_error, o.ours, extra = o.ours.error, lenient, ("--lenient",)

    # fmi-cross-check results are made with the input file; the Reference FMUs' are of the
    # default experiment, without one.
    reference_input = o.input_used if case.reference_kind == "tool" else None
    if reference is not None and o.ours.ok:
        if reference_input == o.input_used:
            o.ours_for_reference = o.ours
        else:
            o.ours_for_reference = run_cosim(case, s, d / "cosim_reference.csv", reference_input, extra)
        if o.ours_for_reference.ok:
            o.vs_reference = compare(o.ours_for_reference.table, o.prefix, reference)

    outputs = None
    if o.ours.ok:
        outputs = array_names([n[len(o.prefix):] for n in o.ours.table.names[1:]])
    o.fmpy = run_fmpy(case, s, d / "fmpy.csv", o.input_used, outputs, validate=True)
    if not o.fmpy.ok and not o.fmpy.error.startswith("timed out"):
        unvalidated = run_fmpy(case, s, d / "fmpy.csv", o.input_used, outputs, validate=False)
        if unvalidated.ok:
            o.fmpy, o.fmpy_unvalidated = unvalidated, True
    if o.ours.ok and o.fmpy.ok:
        o.vs_fmpy = compare(o.ours.table, o.prefix, o.fmpy.table, at_ours=True)
    return o


def cannot_run_reason(error: str, fmu: Path) -> str:
    """A cosim error, shortened to what a table cell needs to say (without the FMU's path,
    which is this machine's)."""
    error = error.replace(str(fmu), fmu.name)
    if "binaries/ contains:" in error:
        found = error.split("binaries/ contains:", 1)[1].strip()
        if found == "nothing":
            return "no binaries"
        platforms = sorted({f.split("/")[0] for f in found.split(", ")})
        if all(p.startswith("win") for p in platforms):
            return f"Windows-only binaries ({', '.join(platforms)})"
        return f"no linux64 binary (has {', '.join(platforms)})"
    m = re.search(r"([\w.+-]+\.so[.\d]*): cannot open shared object file", error)
    if m:
        return f"needs {m.group(1)}, not installed here"
    m = re.search(r"undefined symbol: (\S+)", error)
    if m:
        return f"undefined symbol {m.group(1)}"
    if "Co-Simulation" in error:
        return "no Co-Simulation interface"
    m = re.search(r"invalid model description \S+: (.*)", error)
    if m:
        return f"model description: {m.group(1)}"
    return error.removeprefix("error: ")


# ---------------------------------------------------------------------------------------
# The fmpy side, in its own process


def _fmpy_main(spec_path: str) -> int:
    import numpy as np
    from fmpy import simulate_fmu
    from fmpy.util import read_csv

    spec = json.loads(Path(spec_path).read_text())
    signals = read_csv(spec["input"]) if spec["input"] else None
    me = spec.get("model_exchange", False)
    # Model Exchange: fmpy's CVode at the output interval, without its extra rows at events
    # (cosim records them only when asked).
    extra = {"solver": "CVode", "record_events": False} if me else {}
    try:
        result = simulate_fmu(
            spec["fmu"], validate=spec["validate"],
            fmi_type="ModelExchange" if me else "CoSimulation",
            start_time=spec["start"], stop_time=spec["stop"], output_interval=spec["step"],
            relative_tolerance=spec["tolerance"], input=signals, output=spec["outputs"],
            **extra,
        )
    except Exception as e:
        print(f"fmpy: {type(e).__name__}: {one_line(str(e))}", file=sys.stderr)
        return 1
    names = list(result.dtype.names)
    with open(spec["out"], "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(names)
        for row in result:
            cells = []
            for n in names:
                x = row[n]
                if isinstance(x, np.ndarray):
                    cells.append(" ".join(repr(float(e)) for e in x.flat))
                elif isinstance(x, (bool, np.bool_)):
                    cells.append("1" if x else "0")
                elif isinstance(x, (int, np.integer)):
                    cells.append(str(int(x)))
                else:
                    cells.append(repr(float(x)))
            w.writerow(cells)
    return 0


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "fmpy":
        sys.exit(_fmpy_main(sys.argv[2]))
    print("usage: corpus.py fmpy SPEC.json", file=sys.stderr)
    sys.exit(2)
