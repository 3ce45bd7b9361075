import csv
import json

import numpy as np
import pytest

import marl_highway
from marl_highway.cli import main
from marl_highway.experiments.multi import AGENT_COLUMNS, train
from marl_highway.learners import make

C = {c: k for k, c in enumerate(AGENT_COLUMNS)}


def rows_of(rows, agent):
    return [r for r in rows if r[C["agent"]] == agent]


def test_three_learning_egos_give_a_row_each_per_episode_and_name_collision_partners():
    tr = train("multi-ego-3", {"ego_0": "sarsa", "ego_1": "qlearning", "ego_2": "dyna_q"}, episodes=8, seed=3)
    assert len(tr.rows) == 24
    assert {r[C["algorithm"]] for r in tr.rows} == {"sarsa", "qlearning", "dyna_q"}
    agents = set(tr.env.possible_agents)
    by_episode = {(r[C["episode"]], r[C["agent"]]): r for r in tr.rows}
    named = 0
    for r in tr.rows:
        partners = [p for p in r[C["collided_with"]].split(";") if p]
        assert bool(partners) == bool(r[C["collision"]])
        assert set(partners) <= agents - {r[C["agent"]]}
        for p in partners:  # a learner it hit names it back
            if (r[C["episode"]], p) in by_episode:
                assert r[C["agent"]] in by_episode[r[C["episode"]], p][C["collided_with"]].split(";")
        named += len(partners)
    assert named > 0
    assert [r[C["episode"]] for r in rows_of(tr.rows, "ego_0")] == list(range(1, 9))


def test_env_infos_name_who_collided_with_whom():
    env = marl_highway.parallel_env("paper-n5", traffic={"n_per_lane": 1})
    env.reset(seed=0, options={"initial_state": {"ego_0": {"x": 0.0, "v": 30.0, "lane": 1},
                                                 "veh_0": {"x": 20.0, "v": 10.0, "lane": 1},
                                                 "veh_1": {"x": 300.0, "v": 20.0, "lane": 2}}})
    *_, infos = env.step({"ego_0": 2, "veh_0": 2, "veh_1": 5})  # the ego keeps 30 m/s into a 10 m/s car
    assert infos["ego_0"]["collided_with"] == ["veh_0"] and infos["veh_0"]["collided_with"] == ["ego_0"]
    assert "collided_with" not in infos["veh_1"]


def test_parameter_sharing_is_one_table_fed_by_every_agent():
    shared = train("multi-ego-3", {"ego_0": "qlearning", "ego_1": "qlearning", "ego_2": "qlearning"}, episodes=4,
                   seed=1, share=True)
    assert len(shared.roster.tables) == 1
    (learner, users), = shared.roster.tables.values()
    assert users == ["ego_0", "ego_1", "ego_2"]
    assert learner.steps == sum(r[C["steps"]] for r in shared.rows) and learner.episode == 4
    assert {r[C["learner"]] for r in shared.rows} == {"shared-qlearning-ego_0"}
    alone = train("multi-ego-3", {"ego_0": "qlearning", "ego_1": "qlearning", "ego_2": "qlearning"}, episodes=4,
                  seed=1)
    assert len(alone.roster.tables) == 3
    # The same instance given to several agents in Python is sharing too.
    one = make("sarsa", 6, seed=0)
    tr = train("multi-ego-3", {"ego_0": one, "ego_2": one}, episodes=2, seed=0)
    assert len(tr.roster.tables) == 1 and tr.roster.learners["ego_0"] is one


def test_everyone_learns_and_policies_act_without_learning():
    everyone = {a: "sarsa" for a in marl_highway.parallel_env("paper-n5").possible_agents}
    tr = train("paper-n5", everyone, episodes=2, seed=0)
    assert len(tr.roster.tables) == 11 and len(tr.rows) == 22
    seen = []

    def brake(obs):
        seen.append(obs)
        return 1  # lane 1, decelerate

    tr = train("paper-n5", {"ego_0": brake}, episodes=1, seed=0, episode={"max_steps": 20})
    assert tr.rows == [] and len(seen) == 20 and tr.env.world.v_mps[0] == 0.0


def test_same_seed_same_rows_and_resume_is_the_uninterrupted_run(tmp_path):
    mapping = {"ego_0": "sarsa", "ego_1": "dyna_q", "veh_2": "double_q"}
    kw = dict(seed=5, traffic="redraw", checkpoint_every=2)
    straight = train("multi-ego-3", mapping, episodes=6, out=tmp_path / "a", **kw)
    assert straight.rows == train("multi-ego-3", mapping, episodes=6, **kw).rows
    train("multi-ego-3", mapping, episodes=3, out=tmp_path / "b", **kw)
    resumed = train("multi-ego-3", mapping, episodes=6, out=tmp_path / "b", resume=True, **kw)
    assert resumed.rows == straight.rows
    for name in straight.roster.tables:
        a, b = (np.load(tmp_path / d / "checkpoints" / f"{name}-000006.npz") for d in ("a", "b"))
        assert sorted(a.files) == sorted(b.files)
        for k in a.files:
            np.testing.assert_array_equal(a[k], b[k])
    assert (tmp_path / "b" / "agents.csv").read_text() == (tmp_path / "a" / "agents.csv").read_text()
    assert (tmp_path / "a" / "learning_curves.png").stat().st_size > 10_000
    assert sorted(p.name for p in (tmp_path / "a" / "checkpoints").iterdir()) == [
        "ego_0-000006.npz", "ego_1-000006.npz", "state.json", "veh_2-000006.npz"]


def test_a_run_killed_while_checkpointing_resumes_from_the_last_complete_checkpoint(tmp_path):
    import shutil

    mapping = {"ego_0": "sarsa", "ego_1": "qlearning"}
    straight = train("multi-ego-3", mapping, episodes=4, seed=2, checkpoint_every=1)
    train("multi-ego-3", mapping, episodes=2, seed=2, out=tmp_path, checkpoint_every=1)
    shutil.copytree(tmp_path / "checkpoints", tmp_path / "at-2")
    train("multi-ego-3", mapping, episodes=3, seed=2, out=tmp_path, checkpoint_every=1, resume=True)
    # Killed after episode 3's tables and rows were written, before its manifest: the
    # manifest of episode 2 and its tables are what a kill leaves (its tables go only after).
    for f in (tmp_path / "at-2").iterdir():
        shutil.copy(f, tmp_path / "checkpoints" / f.name)
    assert (tmp_path / "checkpoints" / "ego_0-000003.npz").exists()
    resumed = train("multi-ego-3", mapping, episodes=4, seed=2, out=tmp_path, checkpoint_every=1, resume=True)
    assert resumed.rows == straight.rows


def test_bad_input_is_refused_before_training(tmp_path):
    with pytest.raises(ValueError, match="'veh_99', which is no vehicle of this scenario"):
        train("multi-ego-3", {"veh_99": "sarsa"}, episodes=1)
    with pytest.raises(ValueError, match="learner for 'ego_0' = 'ppo': allowed values are qlearning"):
        train("multi-ego-3", {"ego_0": "ppo"}, episodes=1)
    with pytest.raises(ValueError, match="tabular learners need the discrete 'paper' observation"):
        train("multi-ego-3", {"ego_0": "sarsa"}, episodes=1, observation={"kind": "kinematic"})
    with pytest.raises(ValueError, match="no checkpoint to resume from"):
        train("multi-ego-3", {"ego_0": "sarsa"}, episodes=1, out=tmp_path / "none", resume=True)
    train("multi-ego-3", {"ego_0": "sarsa"}, episodes=1, out=tmp_path / "c")
    with pytest.raises(ValueError, match="checkpoint was made with other observation space"):
        train("multi-ego-3", {"ego_0": "sarsa"}, episodes=2, out=tmp_path / "c", resume=True,
              observation={"n_d": 20})
    with pytest.raises(ValueError, match="checkpoint was made with other learners"):
        train("multi-ego-3", {"ego_0": "qlearning"}, episodes=2, out=tmp_path / "c", resume=True)
    with pytest.raises(ValueError, match="learner for 'ego_0' has 9 actions"):
        train("multi-ego-3", {"ego_0": make("sarsa", 9)}, episodes=1)


def test_a_checkpoint_is_never_lost_or_mixed_with_another_run(tmp_path, capsys):
    mapping = {"ego_0": "sarsa"}
    train("multi-ego-3", mapping, episodes=2, seed=2, out=tmp_path)
    manifest = (tmp_path / "checkpoints" / "state.json").read_text()
    with pytest.raises(ValueError, match="holds a checkpoint of an earlier run: --resume it, --force"):
        train("multi-ego-3", mapping, episodes=2, seed=2, out=tmp_path)
    for change, message in (({"seed": 3}, "made with seed = 2, now 3"), ({"traffic": "redraw"}, "traffic"),
                            ({"options": {"alpha": 0.5}}, "options")):
        with pytest.raises(ValueError, match=message):
            train("multi-ego-3", mapping, **{"episodes": 4, "seed": 2, **change}, out=tmp_path, resume=True)
    assert (tmp_path / "checkpoints" / "state.json").read_text() == manifest  # untouched by the refusals
    assert len(train("multi-ego-3", mapping, episodes=4, seed=2, out=tmp_path, resume=True).rows) == 4
    args = ["train", "--learner", "ego_0=sarsa", "--episodes", "1", "--seed", "2", "--out", str(tmp_path), "--quiet"]
    assert main(args) == 2 and "--force to start afresh" in capsys.readouterr().err
    assert main(args + ["--force"]) == 0
    assert len((tmp_path / "agents.csv").read_text().splitlines()) == 2


@pytest.mark.parametrize("manifest", ["[1, 2]", "{}", '{"episodes_done": 2}', '{"episodes_done": -1, "files": {}}',
                                      "{not json", '{"episodes_done": 2, "files": {}}'])
def test_a_damaged_manifest_is_one_clear_error(tmp_path, manifest):
    train("multi-ego-3", {"ego_0": "sarsa"}, episodes=2, seed=2, out=tmp_path)
    (tmp_path / "checkpoints" / "state.json").write_text(manifest)
    with pytest.raises(ValueError, match="state.json: (not a marl-highway checkpoint manifest|the checkpoint (is "
                                         "incomplete|was made with other))"):
        train("multi-ego-3", {"ego_0": "sarsa"}, episodes=3, seed=2, out=tmp_path, resume=True)


def test_resume_names_what_is_wrong_with_the_checkpoint_it_reads(tmp_path):
    train("multi-ego-3", {"ego_0": "sarsa"}, episodes=2, seed=2, out=tmp_path)
    manifest = tmp_path / "checkpoints" / "state.json"
    good = manifest.read_text()
    manifest.write_text(good.replace('"ego_0-000002.npz"', '"../../ego_0-000002.npz"'))
    with pytest.raises(ValueError, match="its files must be plain names inside"):
        train("multi-ego-3", {"ego_0": "sarsa"}, episodes=3, seed=2, out=tmp_path, resume=True)
    manifest.write_text(good)
    rows = (tmp_path / "agents.csv").read_text().splitlines()
    (tmp_path / "agents.csv").write_text("\n".join(rows[:2] + [rows[2].replace(",", ";", 3)]) + "\n")
    with pytest.raises(ValueError, match=r"agents\.csv, line 3: not a row this run wrote"):
        train("multi-ego-3", {"ego_0": "sarsa"}, episodes=3, seed=2, out=tmp_path, resume=True)


def test_a_temporary_file_left_by_a_kill_goes_at_the_next_checkpoint(tmp_path):
    train("multi-ego-3", {"ego_0": "sarsa"}, episodes=1, seed=2, out=tmp_path)
    stale = tmp_path / "checkpoints" / ".ego_0-000002.npz.abc123.tmp"
    stale.write_bytes(b"half a table")
    train("multi-ego-3", {"ego_0": "sarsa"}, episodes=2, seed=2, out=tmp_path, resume=True)
    assert not stale.exists()


def test_a_run_without_tabular_learners_checkpoints_any_observation_kind(tmp_path):
    kw = dict(episodes=2, seed=1, out=tmp_path, observation={"kind": "kinematic"})
    first = train("paper-n5", {"ego_0": lambda o: 3}, **kw)
    assert first.done == 2 and (tmp_path / "checkpoints" / "state.json").exists()  # (a policy has no rows)
    with pytest.raises(ValueError, match="made with other observation space"):
        train("paper-n5", {"ego_0": lambda o: 3}, **{**kw, "episodes": 3, "observation": {"kind": "kinematic",
                                                                                           "normalised": True}},
              resume=True)


@pytest.mark.slow
def test_train_cli_runs_resumes_and_refuses_bad_names(tmp_path, capsys):
    out = str(tmp_path / "t")
    args = ["train", "--scenario", "multi-ego-3-idm", "--learner", "ego_0=sarsa", "--learner", "veh_4=qlearning",
            "--episodes", "3", "--out", out, "--quiet"]
    assert main(args) == 0
    assert "ego_0" in capsys.readouterr().out
    assert main(args[:-5] + ["--episodes", "5", "--out", out, "--quiet", "--resume"]) == 0
    assert (tmp_path / "t" / "agents.csv").read_text().count("\n") == 1 + 2 * 5
    # The last episode is recorded: its replay page and trace, the run's own episode.
    from marl_highway.traces import load

    trace = load(tmp_path / "t" / "replay")
    rows = list(csv.DictReader((tmp_path / "t" / "agents.csv").open()))
    ego = next(r for r in rows if r["agent"] == "ego_0" and r["episode"] == "5")
    assert len(trace.t_s) - 1 >= int(ego["steps"]) and (tmp_path / "t" / "replay.html").is_file()
    assert np.nansum(trace.reward[:, 0]) == pytest.approx(float(ego["return"]))
    assert "replay.html" in json.loads((tmp_path / "t" / "run.json").read_text())["files"]
    assert main(["train", "--learner", "ego_7=sarsa", "--episodes", "1", "--out", out]) == 2
    assert "no vehicle of this scenario" in capsys.readouterr().err
    assert main(["train", "--learner", "ego_0=sarsa", "--everyone", "tabu", "--out", out]) == 2


def test_learner_options_reach_the_learners_that_have_them(tmp_path):
    tr = train("multi-ego-3", {"ego_0": "dyna_q", "ego_1": "sarsa"}, episodes=1,
               options={"alpha": 0.5, "discount": 0.9, "planning_steps": 2})
    dyna, sarsa = tr.roster.learners["ego_0"], tr.roster.learners["ego_1"]
    assert (dyna.alpha, dyna.discount, dyna.planning_steps) == (0.5, 0.9, 2)
    assert (sarsa.alpha, sarsa.discount) == (0.5, 0.9) and not hasattr(sarsa.options, "planning_steps")
    with pytest.raises(ValueError, match="option 'temperature': no learner has it; the options are alpha, "):
        train("multi-ego-3", {"ego_0": "sarsa"}, episodes=1, options={"temperature": 2.0})
    with pytest.raises(ValueError, match=r"planning_steps = -1: allowed range is \[0, inf\]"):
        train("multi-ego-3", {"ego_0": "sarsa"}, episodes=1, options={"planning_steps": -1})
    # The CLI's flags are the options' fields; what a run was given is recorded whole.
    from marl_highway.cli import main
    out = tmp_path / "run"
    assert main(["train", "--learner", "ego_0=dyna_q", "--episodes", "1", "--planning-steps", "3", "--alpha", "0.4",
                 "--out", str(out), "--quiet"]) == 0
    import json
    options = json.loads((out / "run.json").read_text())["run"]["options"]
    assert options["planning_steps"] == 3 and options["alpha"] == 0.4 and options["discount"] == 0.2
    assert options["epsilon"] == {"start": 0.1, "decay": 0.99, "per": "step"}
