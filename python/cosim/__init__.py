"""Run FMI co-simulations from Python: the `cosim` master's `run`, `info` and `sweep`.

Each call does what the command line does with the same arguments, through the same compiled
library: `run` gives a NumPy structured array holding the values `cosim run` writes to its
CSV, `sweep` a pandas DataFrame holding the rows of `cosim sweep`'s CSV, and a failure raises
`cosim.Error` with the command line's one-line message. Simulations run without the GIL, so
Python threads run them in parallel; `sweep(..., client=...)` spreads a sweep over the workers
of a `dask.distributed.Client`.
"""

import json
import math
import os
import tempfile
import time
import uuid
import warnings

import numpy as np

from . import _cosim
from ._cosim import Error

__all__ = ["Error", "info", "run", "sweep", "validate"]
# Named where it can be imported from, so an error raised on a Dask worker unpickles here.
Error.__module__ = "cosim"
__version__ = _cosim.__version__


def _path(value, what):
    try:
        return os.fspath(value)
    except TypeError:
        raise Error(f"{what}: expected a path, got {type(value).__name__}") from None


def _number(value):
    """A value as the command line's text: floats in their shortest round-trip form."""
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    if isinstance(value, str):
        return value
    raise Error(f"{value!r}: expected a number, a bool or a string")


def _params(params):
    if params is None:
        return []
    if not isinstance(params, dict):
        raise Error("params: expected a dict {'instance.variable': value}")
    return [f"{name}={_number(value)}" for name, value in params.items()]


def _step_of(step_of):
    """`{"instance": H}` as `--step-of INSTANCE=H` pairs."""
    if step_of is None:
        return []
    if not isinstance(step_of, dict):
        raise Error("step_of: expected a dict {'instance': step}")
    pairs = []
    for name, h in step_of.items():
        if not isinstance(name, str):
            raise Error(f"step_of: the instance {name!r} is not a string")
        try:
            pairs.append((name, float(h)))
        except (TypeError, ValueError):
            raise Error(f"step_of: {name}={h!r} is not a number") from None
    return pairs


def _names(value, what):
    if value is None:
        return []
    if isinstance(value, str):
        return [v for v in value.split(",")] if value else []
    try:
        return [str(v) for v in value]
    except TypeError:
        raise Error(f"{what}: expected a list of names") from None


def _choice(value, what):
    if value is None or isinstance(value, str):
        return value
    raise TypeError(f"{what} must be a string or None, not {type(value).__name__}")


def _slave_host():
    """The `cosim-slave-host` script installed with this module (its `[project.scripts]`),
    which `isolate=True` starts once per FMU, as the command line starts itself."""
    import shutil
    import sysconfig

    name = "cosim-slave-host"
    found = shutil.which(name, path=sysconfig.get_path("scripts")) or shutil.which(name)
    if found is None:
        raise Error(f"isolate=True: the {name} script that comes with the cosim module is "
                    f"not installed (reinstall the module with pip)")
    return found


def _time(value, what):
    if value is None:
        return None
    try:
        return float(value)
    except (TypeError, ValueError):
        raise Error(f"{what}: expected a number, got {value!r}") from None


def _input_csv(array):
    """A structured array with a `time` field as the input file's CSV text."""
    names = array.dtype.names
    if not names or "time" not in names:
        raise Error("input: expected a path or a structured array with a `time` field")
    columns = ["time"] + [n for n in names if n != "time"]

    def text(value):
        if isinstance(value, (bool, np.bool_)):
            return "1" if value else "0"
        if isinstance(value, (int, np.integer)):
            return str(int(value))
        return repr(float(value))

    lines = [",".join('"' + n.replace('"', '""') + '"' for n in columns)]
    for row in array:
        lines.append(",".join(text(row[n]) for n in columns))
    return "\n".join(lines) + "\n"


def run(system, stop=None, step=None, start=None, parameter_set=None, params=None,
        algorithm="gauss-seidel", variables=None, input=None, output_interval=None,
        tolerance=None, lenient=False, extrapolation=0, adaptive=None, atol=None,
        min_step=None, max_step=None, stats=None, isolate=False, call_timeout=None,
        compat=None, constant_step=False, nan="stop", interface_type=None, solver=None,
        record_events=False, real_time=None, loop_solver="newton", loop_tolerance=None,
        max_loop_iterations=None, loop_relaxation=None, out=None, step_of=None, scenario=None):
    """Simulates `system` (an SSP or a single FMU) as `cosim run` does.

    Returns a NumPy structured array with one record per result row: the field `time`, then
    one field per recorded variable named as `cosim run`'s CSV columns (`instance.variable`
    in a system, the bare variable name for a single FMU) (float64 for a Real, int32 for
    an Integer or Enumeration, bool for a Boolean; uint32, int64 and uint64 for an FMI 3.0
    UInt32, Int64 and UInt64), each value exactly the one `cosim run`
    writes to its CSV. `params` is a dict `{"controller.k1": 20.0}` (as `--param`),
    `variables` a list of names or globs (as `--variables`), `input` the path of an input
    CSV or a structured array with a `time` field (as `--input`), `extrapolation` 0, 1 or 2
    (as `--extrapolation`). `adaptive` is the relative tolerance of the error-controlled
    step, with `atol`, `min_step` and `max_step` (as `--adaptive`, `--atol`, `--min-step`,
    `--max-step`); its rows are on the `output_interval` grid (default: `step`). `stats`
    names a JSON file to write the run's counts to, as `--stats` does, once the run has
    completed. `isolate=True` runs each FMU in a child process of its own, with
    `call_timeout` seconds for each call (as `--isolate`, `--call-timeout`); `compat="fmpy"`
    reproduces fmpy's `simulate_ssp` (as `--compat fmpy`); `constant_step=True` passes the
    nominal step to every doStep (as `--constant-step`); `nan="continue"` records a NaN
    output and goes on (as `--nan continue`).
    `interface_type` is "cs" or "me" (as `--interface-type`: default, Co-Simulation where an
    FMU offers it, else Model Exchange) and `solver` "cvode" or "euler", the solver of the
    Model Exchange FMUs (as `--solver`, default "cvode"); `record_events=True` adds the rows
    just before and after each event (as `--record-events`). `step_of` is a dict
    `{"controller": 0.004}`: that component steps every so many seconds, a whole multiple
    of `step` (as `--step-of controller=0.004`); `scenario` the path of a scenario file
    in libcosim's format, YAML or JSON (as `--scenario`; a connected input it acts on is
    recorded as the FMU was given it).
    `real_time` paces the run at
    that many times wall time (as `--real-time`; `real_time=1` is real time), and `stats`
    then also holds `real_time_factor`, the factor achieved; a run that cannot keep up
    warns once. `loop_solver` ("newton" or "fixed-point"), `loop_tolerance`,
    `max_loop_iterations` and `loop_relaxation` say how algebraic loops are iterated (as
    `--loop-solver`, `--loop-tolerance`, `--max-loop-iterations`, `--loop-relaxation`). `out` also writes the rows to
    a results file as `--out` does: CSV, or the Modelica/Dymola MAT format for a name
    ending in .mat, renamed into place when the run completes, the rows of a run that fails
    kept as NAME.incomplete.csv (.mat).

    A run that fails raises `cosim.Error` with the command line's message; when it failed
    after some rows, the exception's `partial` attribute holds them.
    """
    input_path = None
    input_text = None
    if isinstance(input, np.ndarray):
        input_text = ("input array", _input_csv(input))
    elif input is not None:
        input_path = _path(input, "input")
    stats_path = None if stats is None else _path(stats, "stats")
    if call_timeout is not None and not isolate:
        raise Error("call_timeout needs isolate=True")
    host = _slave_host() if isolate else None
    began = time.perf_counter()
    names, formats, data, notes, failure, ended, counted, paced = _cosim.run(
        _path(system, "system"),
        _time(stop, "stop"),
        _time(step, "step"),
        _time(start, "start"),
        parameter_set,
        _params(params),
        algorithm,
        _names(variables, "variables"),
        input_path,
        input_text,
        _time(output_interval, "output_interval"),
        _time(tolerance, "tolerance"),
        bool(lenient),
        str(extrapolation),
        _time(adaptive, "adaptive"),
        _time(atol, "atol"),
        _time(min_step, "min_step"),
        _time(max_step, "max_step"),
        host,
        _time(call_timeout, "call_timeout"),
        compat,
        bool(constant_step),
        str(nan),
        _choice(interface_type, "interface_type"),
        _choice(solver, "solver"),
        bool(record_events),
        _time(real_time, "real_time"),
        str(loop_solver),
        _time(loop_tolerance, "loop_tolerance"),
        None if max_loop_iterations is None else int(max_loop_iterations),
        _time(loop_relaxation, "loop_relaxation"),
        None if out is None else _path(out, "out"),
        _step_of(step_of),
        None if scenario is None else _path(scenario, "scenario"),
    )
    wall = time.perf_counter() - began
    for note in notes:
        warnings.warn(note, stacklevel=2)
    dtype = np.dtype({"names": names, "formats": formats})
    rows = np.frombuffer(data, dtype=dtype)
    if failure is not None:
        e = Error(failure)
        e.partial = rows
        raise e
    if ended is not None:
        warnings.warn(ended, stacklevel=2)
    if stats_path is not None and counted is not None:
        _write_stats(stats_path, counted, wall, paced)
    return rows


def _write_stats(path, counted, wall, paced=None):
    """The `--stats` JSON, written beside `path` and renamed onto it, as the command line
    writes it; `paced` is a real-time run's achieved factor, a field only such a run has."""
    steps, rejected, calls, min_step, max_step = counted
    fields = {"steps": steps, "rejected": rejected, "do_step_calls": calls,
              "min_step": min_step, "max_step": max_step, "wall_s": wall}
    if paced is not None:
        fields["real_time_factor"] = paced
    text = json.dumps(fields)
    directory = os.path.dirname(os.path.abspath(path))
    fd, temporary = tempfile.mkstemp(prefix=".cosim-stats-", suffix=".tmp", dir=directory)
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text + "\n")
        os.replace(temporary, path)
    except BaseException:
        os.unlink(temporary)
        raise


def info(system):
    """Describes an SSP or an FMU as `cosim info` does, as a dict: `system`, `kind` ("ssp"
    or "fmu"), `components` (each with `name`, `model`, `fmi_version`, `variables`, ...),
    `connections` (each `{"from": "plant.q1", "to": "controller.q1"}`) and `parameter_sets`
    (name to `{parameter: value}`)."""
    return _cosim.info(_path(system, "system"))


def validate(path):
    """Checks an FMU or an SSP as `cosim validate` does and returns the problems found, one
    string each (the command line's lines, without the count); an empty list when there is
    none. A path that does not exist raises `cosim.Error`."""
    return _cosim.validate(_path(path, "path"))


# `tolerance` is the settling band's old name, still taken inside `metrics`, where it cannot
# be mistaken for the FMUs' tolerance (the `tolerance` keyword of `sweep`).
_METRIC_KEYS = {"torque", "error", "settling_band", "tolerance", "rms_from"}
# The metrics of any variable, as `cosim sweep --metric KIND=NAME,...`.
_METRIC_KINDS = ("final", "min", "max", "mean", "rms", "peak_abs", "settling_time")


def _grid(grid):
    texts = []
    for name, values in (grid or {}).items():
        if isinstance(values, str):
            texts.append(f"{name}={values}")
        else:
            try:
                listed = [_number(float(v)) for v in values]
            except (TypeError, ValueError):
                raise Error(f"grid {name}: expected a list of numbers or 'START:STOP:COUNT'") \
                    from None
            texts.append(f"{name}={','.join(listed)}")
    return texts


def _random(random):
    texts = []
    for name, bounds in (random or {}).items():
        try:
            low, high = bounds
            texts.append(f"{name}={_number(float(low))}..{_number(float(high))}")
        except (TypeError, ValueError):
            raise Error(f"random {name}: expected a (LOW, HIGH) pair") from None
    return texts


def _sweep_arguments(system, stop, step, grid, random, samples, seed, metrics, parameter_set,
                     start, params, algorithm, threads, input, extrapolation=0, adaptive=None,
                     atol=None, min_step=None, max_step=None, tolerance=None,
                     constant_step=False, nan="stop", interface_type=None, solver=None,
                     step_of=None, scenario=None, loop_solver="newton", loop_tolerance=None,
                     max_loop_iterations=None, loop_relaxation=None):
    """The arguments of `_cosim.Sweep`, a tuple that also keys a worker's loaded sweeps."""
    metrics = dict(metrics or {})
    unknown = set(metrics) - _METRIC_KEYS - set(_METRIC_KINDS)
    if unknown:
        raise Error(f"metrics: unknown key {sorted(unknown)[0]!r} (expected torque, error, "
                    f"settling_band, rms_from or one of {', '.join(_METRIC_KINDS)})")
    kinds = tuple(f"{kind}={','.join(_names(metrics[kind], kind))}"
                  for kind in _METRIC_KINDS if kind in metrics)
    band = metrics.get("settling_band", metrics.get("tolerance", 0.01))
    return (
        _path(system, "system"),
        tuple(_grid(grid)),
        tuple(_random(random)),
        16 if samples is None else int(samples),
        1 if seed is None else int(seed),
        _time(stop, "stop"),
        _time(step, "step"),
        _time(start, "start"),
        parameter_set,
        tuple(_params(params)),
        algorithm,
        None if threads is None else int(threads),
        # Absent: the library's defaults, this project's columns where the system has them.
        tuple(_names(metrics["torque"], "torque")) if "torque" in metrics else None,
        tuple(_names(metrics["error"], "error")) if "error" in metrics else None,
        kinds,
        float(band),
        float(metrics.get("rms_from", 2.0)),
        None if input is None else _path(input, "input"),
        str(extrapolation),
        _time(adaptive, "adaptive"),
        _time(atol, "atol"),
        _time(min_step, "min_step"),
        _time(max_step, "max_step"),
        _time(tolerance, "tolerance"),
        bool(constant_step),
        str(nan),
        _choice(interface_type, "interface_type"),
        _choice(solver, "solver"),
        tuple(_step_of(step_of)),
        None if scenario is None else _path(scenario, "scenario"),
        str(loop_solver),
        _time(loop_tolerance, "loop_tolerance"),
        None if max_loop_iterations is None else int(max_loop_iterations),
        _time(loop_relaxation, "loop_relaxation"),
    )


def _open_sweep(arguments):
    a = list(arguments)
    for i in (1, 2, 9, 12, 13, 14, 28):
        if a[i] is not None:
            a[i] = list(a[i])
    return _cosim.Sweep(*a)


def _frame(sweep, outcomes):
    """The DataFrame of `cosim sweep`'s CSV: `run`, the swept parameters, the metrics (NaN
    where the run failed), then `error` (empty where it succeeded)."""
    import pandas as pd

    names, metric_names, runs = sweep.names, sweep.metric_names, sweep.runs
    columns = {"run": np.arange(len(runs), dtype=np.int64)}
    values = np.array(runs, dtype=np.float64).reshape(len(runs), len(names))
    for j, name in enumerate(names):
        columns[name] = values[:, j]
    metric = np.full((len(runs), len(metric_names)), np.nan)
    errors = []
    for i, (m, e) in enumerate(outcomes):
        if m is not None:
            metric[i, :] = m
        errors.append("" if e is None else e)
    for j, name in enumerate(metric_names):
        columns[name] = metric[:, j]
    columns["error"] = pd.array(errors, dtype=object)
    return pd.DataFrame(columns)


def sweep(system, stop=None, step=None, grid=None, random=None, samples=None, seed=None,
          metrics=None, parameter_set=None, client=None, *, start=None, params=None,
          algorithm="gauss-seidel", threads=None, input=None, batch_size=None,
          extrapolation=0, adaptive=None, atol=None, min_step=None, max_step=None,
          tolerance=None, constant_step=False, nan="stop", interface_type=None, solver=None,
          step_of=None, scenario=None, loop_solver="newton", loop_tolerance=None,
          max_loop_iterations=None, loop_relaxation=None):
    """Runs a parameter sweep as `cosim sweep` does and returns its rows as a DataFrame.

    `grid` maps a parameter to a list of values or to `"START:STOP:COUNT"`; `random` maps
    one to a `(LOW, HIGH)` pair, drawn `samples` times (default 16) from `seed` (default 1);
    with both, every grid point runs with every sample. `metrics` may map a metric kind
    (final, min, max, mean, rms, peak_abs, settling_time) to a list of variables, as
    `--metric KIND=NAME,...`, and may set `torque` and
    `error` (lists of columns), `settling_band` and `rms_from`, as the command line's flags
    of those names; `tolerance` is the relative tolerance passed to every FMU, as
    `cosim run --tolerance` (default: each FMU's DefaultExperiment tolerance); `extrapolation` is `--extrapolation`, and
    `adaptive`, `atol`, `min_step` and `max_step` are `--adaptive` and its companions;
    `constant_step`, `nan`, `interface_type`, `solver`, `step_of`, `scenario`,
    `loop_solver`, `loop_tolerance`, `max_loop_iterations` and `loop_relaxation` are as for
    `run` (the last four: how every run iterates the system's algebraic loops, as
    `cosim sweep --loop-solver` and its companions). The rows are `cosim sweep`'s: `run`, the swept
    values, the metrics, and `error`, empty for a run that completed and else why it failed.

    Without `client` the runs go to `threads` threads here (default: every core), in chunks
    of a few seconds: Ctrl-C stops the sweep between two (KeyboardInterrupt). With a
    `dask.distributed.Client` they are Dask tasks of `batch_size` runs each (default: about
    four tasks per worker thread); each worker loads the system once and reuses it, and a
    lost worker's tasks are run again elsewhere. The system's path (made absolute here) must
    then name the same files on every worker.
    """
    arguments = _sweep_arguments(system, stop, step, grid, random, samples, seed, metrics,
                                 parameter_set, start, params, algorithm, threads, input,
                                 extrapolation, adaptive, atol, min_step, max_step, tolerance,
                                 constant_step, nan, interface_type, solver, step_of,
                                 scenario, loop_solver, loop_tolerance, max_loop_iterations,
                                 loop_relaxation)
    # Loaded here too, so a bad sweep is refused here with the command line's message.
    local = _open_sweep(arguments)
    count = len(local.runs)
    if client is None:
        outcomes = _run_here(local, count)
    else:
        outcomes = _run_on_dask(client, arguments, count, batch_size)
    frame = _frame(local, outcomes)
    if count and all(e is not None for _, e in outcomes):
        e = Error(f"every run failed; the first: {outcomes[0][1]}")
        e.result = frame
        raise e
    return frame


# An in-process sweep runs in chunks of about this many seconds: Ctrl-C (KeyboardInterrupt)
# stops it between two chunks, and a chunk's last runs leave few threads idle.
_CHUNK_SECONDS = 2.0


def _run_here(local, count):
    """Every run of the sweep on this machine's threads, in run order."""
    outcomes = []
    threads = max(1, local.threads)
    chunk = 2 * threads
    start = 0
    while start < count:
        indices = list(range(start, min(start + chunk, count)))
        began = time.perf_counter()
        outcomes.extend(local.run(indices))
        per_run = (time.perf_counter() - began) / len(indices)
        start += len(indices)
        chunk = int(min(max(_CHUNK_SECONDS / max(per_run, 1e-9), 2 * threads), 1 << 16))
    return outcomes


def _absolute(arguments):
    """The arguments with the system's, the input's and the scenario's paths made absolute
    here: a worker resolves a relative path in its own working directory, not in the
    caller's."""
    a = list(arguments)
    # The system, the input file after the metrics, the scenario last (`_sweep_arguments`).
    for i in (0, 17, 29):
        if a[i] is not None:
            a[i] = os.path.abspath(a[i])
    return tuple(a)


def _run_on_dask(client, arguments, count, batch_size):
    from . import _dask

    arguments = _absolute(arguments)

    if batch_size is None:
        slots = sum(client.nthreads().values()) or 1
        batch_size = max(1, math.ceil(count / (4 * slots)))
    batch_size = int(batch_size)
    if batch_size < 1:
        raise Error(f"batch_size must be at least 1, got {batch_size}")
    token = uuid.uuid4().hex
    starts = list(range(0, count, batch_size))
    futures = [
        client.submit(_dask.run_batch, arguments, list(range(s, min(s + batch_size, count))),
                      key=f"cosim-sweep-{token}-{n}", pure=False)
        for n, s in enumerate(starts)
    ]
    try:
        batches = client.gather(futures)
    finally:
        for f in futures:
            f.release()
    return [outcome for batch in batches for outcome in batch]
