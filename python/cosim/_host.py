"""`cosim-slave-host`: the child process of `cosim.run(..., isolate=True)`, serving one FMU
instance to the master as `cosim slave-host` does for the command line. Its arguments are
the command line's: `slave-host FMU NAME [--logging-on] [--verbose] [--model-exchange
INTEGRATION]`."""

import signal
import sys


def main():
    # As the command line's child: Ctrl-C ends it at once (the master keeps the rows), and
    # Python's own handler, which only acts between bytecodes, would never run.
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    args = sys.argv[1:]
    if len(args) < 3 or args[0] != "slave-host":
        sys.stderr.write("usage: cosim-slave-host slave-host FMU NAME [--logging-on] [--verbose]\n")
        return 2
    fmu, name, rest = args[1], args[2], args[3:]
    # The integration a Model Exchange FMU runs with, as the master chose it.
    model_exchange = None
    if "--model-exchange" in rest:
        at = rest.index("--model-exchange")
        if at + 1 >= len(rest):
            sys.stderr.write("cosim-slave-host: --model-exchange needs its value\n")
            return 2
        model_exchange = rest[at + 1]
        rest = rest[:at] + rest[at + 2:]
    flags = set(rest)
    unknown = flags - {"--logging-on", "--verbose"}
    if unknown:
        sys.stderr.write(f"cosim-slave-host: unknown flags {sorted(unknown)}\n")
        return 2
    from . import _cosim

    try:
        _cosim.slave_host(fmu, name, "--logging-on" in flags, "--verbose" in flags,
                          model_exchange)
    except _cosim.Error as e:
        sys.stderr.write(f"error: {e}\n")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
