"""The ``microvalue`` command of the package: the command line of the Rust binary."""
import signal
import sys

from ._microvalue import main as _main

# What runs the command line again, for `demo`, which starts each of its steps as a process:
# this process is Python's, not a `microvalue` executable.
PROGRAM = [sys.executable, "-m", "microvalue"]


def run(args):
    """Runs the command line ``args`` in this process; returns its exit status."""
    # Rust writes to the file descriptors directly: what Python buffered goes first.
    sys.stdout.flush()
    sys.stderr.flush()
    return _main([str(a) for a in args], PROGRAM)


def main():
    """Runs ``microvalue`` with this process's arguments and exits with its status."""
    # Ctrl-C stops the command as it stops the binary, rather than waiting for Python to
    # see the signal when the command returns.
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    sys.exit(run(sys.argv[1:]))
