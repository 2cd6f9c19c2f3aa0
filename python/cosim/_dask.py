"""The worker's side of `cosim.sweep(..., client=...)`: a task runs one batch of a sweep's
runs on the sweep as this worker process loaded it, once, for all the batches it gets."""

import collections
import threading

_lock = threading.Lock()
# A few sweeps at most: a worker serves one sweep after another, rarely several at once.
_KEEP = 4
_sweeps = collections.OrderedDict()
# How many times this process loaded a sweep's system (read by the tests).
loads = 0


def _sweep(arguments):
    global loads
    from . import _open_sweep

    with _lock:
        sweep = _sweeps.get(arguments)
        if sweep is None:
            sweep = _open_sweep(arguments)
            loads += 1
            _sweeps[arguments] = sweep
            while len(_sweeps) > _KEEP:
                _sweeps.popitem(last=False)
        else:
            _sweeps.move_to_end(arguments)
        return sweep


def run_batch(arguments, indices):
    """The outcomes of the runs `indices` of the sweep of `arguments`: per run, its metrics
    or why it failed. One thread: Dask gives each of a worker's threads a task of its own."""
    return _sweep(arguments).run(indices, threads=1)
