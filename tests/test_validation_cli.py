"""The command line never prints a traceback: unexpected errors, a closed pipe, Ctrl-C."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from redres import cli
from redres.model.loading import bundled_robots

REDRES = Path(sys.executable).parent / "redres"
"""The installed console script (its entry point is redres._entry:main)."""


def test_an_unexpected_error_is_one_line_with_its_type_and_a_hint(capsys, monkeypatch):
    def broken(args):
        raise RuntimeError("the kernel said no\nand more")

    monkeypatch.setattr(cli, "_command_inspect", broken)
    assert cli.main(["inspect", "3prrr"]) == 1
    stderr = capsys.readouterr().err
    assert stderr == ("redres: error: unexpected RuntimeError: the kernel said no and more "
                      "(run with --debug for the trace)\n")


@pytest.mark.parametrize("argv", [["--debug", "inspect", "3prrr"], ["inspect", "3prrr", "--debug"]])
def test_debug_shows_the_trace(monkeypatch, argv):
    def broken(args):
        raise RuntimeError("the kernel said no")

    monkeypatch.setattr(cli, "_command_inspect", broken)
    with pytest.raises(RuntimeError, match="the kernel said no"):
        cli.main(argv)


def test_out_of_memory_is_one_line(capsys, monkeypatch):
    def hungry(args):
        raise MemoryError()

    monkeypatch.setattr(cli, "_command_inspect", hungry)
    assert cli.main(["inspect", "3prrr"]) == 1
    assert capsys.readouterr().err == "redres: error: out of memory: (no message) (run with --debug for the trace)\n"


@pytest.mark.skipif(not REDRES.exists(), reason="the console script is not installed")
def test_a_closed_pipe_ends_quietly():
    result = subprocess.run(f"'{REDRES}' inspect 3prrr --json | true", shell=True, capture_output=True, text=True,
                            timeout=120)
    assert result.stderr == ""


@pytest.mark.skipif(not REDRES.exists(), reason="the console script is not installed")
@pytest.mark.parametrize("delay", [0.3, 1.0, 2.0, 4.0])
def test_ctrl_c_at_any_moment_is_one_line_and_130(tmp_path, delay):
    """Interrupted during the imports (Pinocchio, SciPy), the load or the plan: one line, status 130."""
    task = tmp_path / "long.toml"  # the bundled task slowed down 5 times, at a fine step: 100000 samples,
    task.write_text(bundled_robots()["3prrr"].parent.joinpath("tasks", "pick_and_place.toml").read_text()
                    .replace("dt = 0.002", "dt = 0.0001")  # over 10 s of planning (4 s for 20000 samples
                    .replace("durations = [1.0, 1.0]", "durations = [5.0, 5.0]"))  # on an idle machine)
    process = subprocess.Popen([str(REDRES), "plan", "3prrr", "--task", str(task), "--out", str(tmp_path / "p.npz")],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(delay)
    process.send_signal(signal.SIGINT)
    stdout, stderr = process.communicate(timeout=120)
    assert process.returncode == 130, stderr
    assert stderr == "redres: interrupted\n"


def test_warnings_are_one_line(capsys, monkeypatch):
    import warnings

    monkeypatch.setattr(warnings, "showwarning", warnings.showwarning)  # restored after the test

    def warns(args):
        warnings.warn("a joint_name names\nno joint", UserWarning, stacklevel=2)

    monkeypatch.setattr(cli, "_command_inspect", warns)
    assert cli.main(["inspect", "3prrr"]) == 0
    assert capsys.readouterr().err == "redres: warning: a joint_name names no joint\n"


@pytest.mark.parametrize("argv, message", [
    (["plan", "panda", "--parametrisation", "foo"], "argument --parametrisation: invalid choice: 'foo'"),
    (["plan", "3prrr", "--bogus"], "unrecognized arguments: --bogus"),
    ([], "the following arguments are required: COMMAND"),
    (["run"], "the following arguments are required: plan"),
])
def test_argument_errors_are_one_line(capsys, argv, message):
    """argparse prints its usage block before the error; redres prints the error alone."""
    with pytest.raises(SystemExit) as exited:
        cli.main(argv)
    assert exited.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and "--help" in err and "usage:" not in err
