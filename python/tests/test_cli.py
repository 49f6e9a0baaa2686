"""The command line from Python: in process, and as the `microvalue` script."""
import re
import subprocess
import sys

import microvalue
from microvalue import _cli


def test_help_lists_the_commands(script):
    done = subprocess.run([script, "--help"], capture_output=True, text=True)
    assert done.returncode == 0
    for command in ["import", "train", "export", "inspect", "act", "demo"]:
        assert re.search(rf"^\s+{command}\s", done.stdout, re.M), command


def test_the_program_demo_starts_its_steps_with_runs_the_command_line():
    # `demo` runs each step as `PROGRAM + step arguments`.
    done = subprocess.run(_cli.PROGRAM + ["inspect", "--help"], capture_output=True, text=True)
    assert done.returncode == 0 and "Usage: microvalue inspect" in done.stdout, done.stderr
    assert _cli.PROGRAM[0] == sys.executable


def test_an_error_is_one_line_and_status_1(script, tmp_path):
    done = subprocess.run([script, "inspect", str(tmp_path / "missing.mvb")],
                          capture_output=True, text=True)
    assert done.returncode == 1
    assert done.stderr.startswith("Error: ") and done.stderr.count("\n") == 1


def test_in_process_runs_give_the_exit_status(tmp_path):
    assert microvalue.cli(["inspect", tmp_path / "missing.mvb"]) == 1
    assert microvalue.cli(["no-such-command"]) == 2
    assert microvalue.cli(["planar", "collect", "--episodes", 2, "--out", tmp_path / "p.mvd"]) == 0
