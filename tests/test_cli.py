import subprocess
import sys

import pytest

from marl_highway.cli import build_parser, main


def subcommands():
    parser = build_parser()
    action = next(a for a in parser._actions if a.dest == "command")
    return sorted(action.choices)


@pytest.mark.parametrize("command", [[]] + [[c] for c in subcommands()])
def test_every_command_has_help(command, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(command + ["--help"])
    assert exit_info.value.code == 0
    assert "usage: marl-highway" in capsys.readouterr().out


def test_scenarios_lists_builtins(capsys):
    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out
    assert "paper-n5" in out and "paper-n10" in out


def test_run_prints_a_summary(capsys):
    assert main(["run", "--scenario", "paper-n10", "--steps", "50", "--seed", "1"]) == 0
    out = capsys.readouterr().out
    assert "ego_0: distance" in out and "collisions" in out and "steps/s" in out


def test_bad_input_is_one_clear_line(capsys):
    assert main(["run", "--set", "traffic.n_per_lane=-3"]) == 2
    err = capsys.readouterr().err
    assert "traffic.n_per_lane = -3: allowed range" in err and "Traceback" not in err


def test_console_script_entry_point():
    out = subprocess.run([sys.executable, "-m", "marl_highway.cli", "scenarios"], capture_output=True, text=True)
    assert out.returncode == 0 and "paper-n5" in out.stdout
