"""The command line as a Unix tool: a reader that goes away (`raps tasks | head`) ends it quietly, and an
unknown command is an error naming the commands, with or without --help."""

import subprocess
import sys
from pathlib import Path

import pytest

from raps.cli import COMMANDS, main

SIX = str(Path(__file__).resolve().parents[1] / "experiments" / "metaworld-six.yaml")


@pytest.mark.parametrize(
    "argv", [["tasks"], ["sweep", SIX, "--dry-run"], ["--help"], ["bench", "--help"]], ids=" ".join
)
def test_a_closed_pipe_ends_the_command_quietly(argv):
    proc = subprocess.Popen(
        [sys.executable, "-m", "raps.cli", *argv], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    proc.stdout.close()  # the reader is gone before the first line, as `| head` leaves it
    err = proc.stderr.read()
    assert proc.wait(timeout=120) in (0, 141)  # 141: ended by SIGPIPE, as `yes | head` reports it
    assert "Traceback" not in err and "BrokenPipe" not in err and "Exception ignored" not in err, err


@pytest.mark.parametrize("help_flag", [[], ["--help"]])
def test_an_unknown_command_is_an_error_naming_the_commands(help_flag, capsys):
    assert main(["nosuchcommand", *help_flag]) == 2
    captured = capsys.readouterr()
    assert "unknown command 'nosuchcommand'" in captured.err and ", ".join(COMMANDS) in captured.err
    assert captured.out == ""


def test_an_unknown_benchmark_is_an_error_naming_the_benchmarks(capsys):
    assert main(["bench", "nosuchbench", "--help"]) == 2
    err = capsys.readouterr().err
    assert "unknown benchmark 'nosuchbench'" in err and "overhead" in err and "import-time" in err
