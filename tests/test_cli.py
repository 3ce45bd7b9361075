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


def test_an_output_path_that_cannot_be_written_is_refused_before_any_work(tmp_path, capsys):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    for command in (["replicate", "--seeds", "1", "--episodes", "1"], ["readings", "--quick"],
                    ["study", "comm-degradation", "--quick"]):
        assert main(command + ["--out", str(blocker / "out"), "--quiet"]) == 2
        err = capsys.readouterr().err
        assert "--out" in err and "cannot write there" in err and "Traceback" not in err
    assert blocker.read_text() == "not a folder"


def test_ctrl_c_is_one_line_and_exit_130(tmp_path, monkeypatch, capsys):
    import marl_highway.experiments.replicate as rep

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt
    monkeypatch.setattr(rep, "run_all", interrupted)
    assert main(["replicate", "--seeds", "1", "--episodes", "1", "--out", str(tmp_path), "--quiet"]) == 130
    assert capsys.readouterr().err.strip() == "marl-highway replicate: interrupted"


@pytest.mark.parametrize("command", [["run", "--steps", "1"], ["train", "--episodes", "1"]])
def test_a_negative_seed_is_refused_by_name(command, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(command + ["--seed", "-1"])
    assert exit_.value.code == 2 and "argument --seed: -1: must be an integer >= 0" in capsys.readouterr().err


def test_a_damaged_database_is_one_line(tmp_path, capsys):
    db = tmp_path / "s.sqlite"
    assert main(["sweep", "--scenario", "paper-n5-lossy", "--set", "comms.channel.loss=0.1", "--seeds", "1",
                 "--episodes", "1", "--db", str(db), "--quiet"]) == 0
    raw = bytearray(db.read_bytes())
    raw[100:4096] = bytes(len(raw[100:4096]))  # the first page's schema, zeroed
    db.write_bytes(bytes(raw))
    for f in tmp_path.glob("s.sqlite-*"):
        f.unlink()
    assert main(["export", "--db", str(db), "--csv", str(tmp_path / "out.csv")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and ("damaged" in err or "not a marl-highway sweep database" in err)


@pytest.mark.parametrize("command", [["replicate"], ["sweep", "--set", "comms.channel.loss=0.1"],
                                     ["study", "comm-degradation"], ["readings"]])
def test_workers_below_one_are_refused_by_name(command, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(command + ["--workers", "0"])
    assert exit_.value.code == 2 and "argument --workers: 0: must be an integer >= 1" in capsys.readouterr().err


@pytest.mark.parametrize("asked_first", [False, True])
def test_neighbour_table_and_render_before_reset_say_so(asked_first):
    """Also once the step's constants were asked for (which starts a world, but no episode)."""
    import marl_highway

    env = marl_highway.parallel_env("paper-n5", render_mode="rgb_array")
    if asked_first:
        assert env.comms_path == "direct" and env.world is not None
    with pytest.raises(RuntimeError, match=r"neighbour_table\(\) called before reset\(\)"):
        env.neighbour_table("ego_0")
    with pytest.raises(RuntimeError, match=r"render\(\) called before reset\(\)"):
        env.render()
