"""`cosim-slave-host`: the child process of `cosim.run(..., isolate=True)`, serving one FMU
instance to the master as `cosim slave-host` does for the command line. Its arguments are
the command line's: `slave-host FMU NAME [--logging-on] [--verbose]`."""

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
    fmu, name, flags = args[1], args[2], set(args[3:])
    unknown = flags - {"--logging-on", "--verbose"}
    if unknown:
        sys.stderr.write(f"cosim-slave-host: unknown flags {sorted(unknown)}\n")
        return 2
    from . import _cosim

    try:
        _cosim.slave_host(fmu, name, "--logging-on" in flags, "--verbose" in flags)
    except _cosim.Error as e:
        sys.stderr.write(f"error: {e}\n")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
