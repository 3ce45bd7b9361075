"""Episode traces: what they record is what the env did, they round-trip bit for bit, and their
FCD export is valid SUMO input that SUMO's own tools turn into ns-2 mobility."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import marl_highway
from marl_highway.cli import main
from marl_highway.runner import run_episode
from marl_highway.traces import load, recorded, write_fcd


def lossy_episode():
    env = recorded(marl_highway.parallel_env("paper-n5-lossy"))

    def keep(obs, *_):
        if "ego_0" in obs:
            env.last_obs_of_ego = obs["ego_0"]
    summary = run_episode(env, {"ego_0": lambda o: 3}, seed=4, on_step=keep)
    return env, summary


def test_a_trace_records_what_the_env_did_and_recording_changes_nothing():
    env, summary = lossy_episode()
    plain = run_episode(marl_highway.parallel_env("paper-n5-lossy"), {"ego_0": lambda o: 3}, seed=4)
    assert summary.returns == plain.returns and summary.steps == plain.steps
    tr, base = env.trace, env.unwrapped
    assert tr.x_m.shape == (summary.steps + 1, 11) and np.array_equal(tr.x_m[-1], base.world.x_m)
    assert np.array_equal(tr.x_m[0], base.start_x_m) and tr.t_s[-1] == pytest.approx(summary.steps * 1.0)
    assert np.nansum(tr.reward[:, 0]) == pytest.approx(summary.returns["ego_0"])
    assert (tr.action[1:, 0] == 3).all() and (tr.action[0] == -1).all()
    assert tr.obs.shape == (summary.steps + 1, 11, 8) and np.array_equal(tr.obs[-1, 0], env.last_obs_of_ego)
    sent, delivered, dropped = tr.counts.sum(axis=0)
    stats = base.comm_stats()
    assert (sent, delivered, dropped) == (stats["sent"], stats["delivered"], stats["dropped"]) and dropped > 0
    # Every message lands with its step (latency 0.1 s: in the step after it was sent), all but
    # those of the last step, still in the air when the episode ends.
    assert len(tr.links) == delivered - tr.counts[-1, 1] and (tr.links[:, 4] == pytest.approx(1.0))
    last = tr.tables[tr.tables[:, 0] == summary.steps]
    for agent in base.agents:  # the last step's tables are the env's
        i = base.agent_index[agent]
        mine = {base.possible_agents[int(s)]: x for _, r, s, x, *_ in last if r == i}
        assert mine == {s: e["x"] for s, e in base.neighbour_table(agent).items()}


def test_the_links_of_a_direct_channel_worked_out_afterwards_are_those_the_env_delivered():
    env = recorded(marl_highway.parallel_env("paper-n5", comms={"penetration": 0.6}))
    seen = []
    run_episode(env, {"ego_0": lambda o: 3}, seed=2, on_step=lambda *_: seen.append(env.unwrapped.network.last_links))
    tr = env.trace
    for k, (s, r, d, _) in enumerate(seen, start=1):
        mine = tr.links[tr.links[:, 0] == k]
        assert mine[:, 1].tolist() == s.tolist() and mine[:, 2].tolist() == r.tolist() and mine[:, 3].tolist() == \
            d.tolist()


def test_a_saved_trace_loads_bit_for_bit_with_its_config_seed_and_version(tmp_path):
    env, _ = lossy_episode()
    arrays, meta = env.trace.save(tmp_path / "ep")
    again = load(tmp_path / "ep.json")
    for name in ("t_s", "x_m", "v_mps", "lane", "a_mps2", "action", "reward", "obs", "counts", "links", "tables"):
        assert np.array_equal(getattr(again, name), getattr(env.trace, name), equal_nan=True), name
    assert again.meta["seed"] == 4 and again.meta["scenario"]["name"] == "paper-n5-lossy"
    assert again.meta["package_version"] == marl_highway.__version__
    (tmp_path / "bad.json").write_text("[]")
    np.savez(tmp_path / "bad.npz", x=np.zeros(3))
    with pytest.raises(ValueError, match="not a trace this package wrote"):
        load(tmp_path / "bad")


def test_fcd_is_valid_sumo_input_and_becomes_ns2_mobility(tmp_path):
    etree = pytest.importorskip("lxml.etree", reason="lxml is in the test extra")
    sumo = pytest.importorskip("sumo", reason="eclipse-sumo is in the test extra")
    env, summary = lossy_episode()
    fcd = write_fcd(env.trace, tmp_path / "fcd.xml")
    schema = etree.XMLSchema(etree.parse(str(Path(sumo.SUMO_HOME) / "data" / "xsd" / "fcd_file.xsd")))
    doc = etree.parse(str(fcd))
    assert schema.validate(doc), schema.error_log
    assert len(doc.findall("timestep")) == summary.steps + 1
    first = doc.find("timestep").findall("vehicle")
    assert [v.get("id") for v in first] == env.unwrapped.possible_agents
    assert float(first[3].get("x")) == pytest.approx(env.trace.x_m[0, 3], abs=0.005)
    tool = Path(sumo.SUMO_HOME) / "tools" / "traceExporter.py"
    done = subprocess.run([sys.executable, str(tool), "--fcd-input", str(fcd), "--ns2mobility-output",
                           str(tmp_path / "mobility.tcl")], capture_output=True, text=True, timeout=120,
                          env={**os.environ, "SUMO_HOME": sumo.SUMO_HOME})
    assert done.returncode == 0, done.stderr[-2000:]
    mobility = (tmp_path / "mobility.tcl").read_text()
    assert all(f"$node_({k}) set X_" in mobility for k in range(11))


def test_the_cli_records_a_run_and_exports_it(tmp_path, capsys):
    assert main(["run", "--steps", "20", "--scenario", "paper-n5-lossy", "--trace", str(tmp_path / "t")]) == 0
    assert main(["export-fcd", str(tmp_path / "t"), "--out", str(tmp_path / "t.xml")]) == 0
    assert "21 timesteps, 11 vehicles" in capsys.readouterr().out
    assert main(["replay", str(tmp_path / "t.npz"), "--out", str(tmp_path / "t.gif")]) == 0
    assert "21 steps at 4 frames/s" in capsys.readouterr().out and (tmp_path / "t.gif").stat().st_size > 0
    assert main(["export-fcd", str(tmp_path / "missing"), "--out", str(tmp_path / "m.xml")]) == 2
    assert "not a trace this package wrote" in capsys.readouterr().err and not (tmp_path / "m.xml").exists()


def test_a_replay_draws_each_step_as_the_live_env_renders_it(tmp_path):
    from PIL import Image

    from marl_highway.traces import frames, write_video

    env = recorded(marl_highway.parallel_env("paper-n10", render_mode="rgb_array"))
    live = []
    run_episode(env, {"ego_0": lambda o: 3}, seed=1, on_step=lambda *_: live.append(env.render()))
    drawn = list(frames(env.trace))
    assert len(drawn) == len(live) + 1 and all(np.array_equal(a, b) for a, b in zip(drawn[1:], live))
    gif = write_video(env.trace, tmp_path / "episode.gif", fps=5)
    with Image.open(gif) as im:
        assert im.n_frames == len(drawn) and im.info["duration"] == 200 and im.size == drawn[0].shape[1::-1]
    mp4 = write_video(env.trace, tmp_path / "episode.mp4", fps=5)
    import imageio.v2 as imageio

    reader = imageio.get_reader(mp4)
    assert reader.count_frames() == len(drawn) and reader.get_meta_data()["size"] == drawn[0].shape[1::-1]
    with pytest.raises(ValueError, match="allowed suffixes are .gif, .mp4 and .html"):
        write_video(env.trace, tmp_path / "episode.avi")


def test_lost_messages_are_drawn_in_their_own_style_live_and_in_the_replay():
    from marl_highway.render import DROPPED
    from marl_highway.traces import frames

    near = {"ego_0": {"x": 100.0, "v": 20.0, "lane": 1}, "veh_0": {"x": 130.0, "v": 20.0, "lane": 2},
            "veh_1": {"x": 170.0, "v": 20.0, "lane": 1}}
    env = recorded(marl_highway.parallel_env("paper-n5-lossy", render_mode="rgb_array"), dropped=True)
    env.reset(seed=0, options={"initial_state": near})
    live, lost_seen = [], False
    for _ in range(8):
        env.step({a: 3 * (int(env.unwrapped.world.lane[env.unwrapped.agent_index[a]])) + 2 for a in env.agents})
        live.append(env.render())
        s, r, _, ok = env.unwrapped.network.last_attempts
        lost_seen |= bool((~ok).any())
    assert lost_seen and any((f == np.array(DROPPED, np.uint8)).all(axis=2).any() for f in live)
    assert all(np.array_equal(a, b) for a, b in zip(list(frames(env.trace))[1:], live))


def test_a_frame_shows_the_ego_and_the_messages_delivered_in_view():
    from marl_highway.render import EGO, LINK

    near = {"ego_0": {"x": 100.0, "v": 20.0, "lane": 1}, "veh_0": {"x": 140.0, "v": 20.0, "lane": 2}}
    for model, links_drawn in (("ideal", True), ("ground_truth", False)):
        env = marl_highway.parallel_env("paper-n5", render_mode="rgb_array", comms={"model": model})
        env.reset(seed=0, options={"initial_state": near})
        img = env.render()
        assert img.shape[0] % 16 == 0 and (img == np.array(EGO, np.uint8)).all(axis=2).any()
        assert (img == np.array(LINK, np.uint8)).all(axis=2).any() == links_drawn, model


def test_dropped_true_records_every_message_and_its_fate_with_the_same_episode():
    plain, _ = lossy_episode()
    env = recorded(marl_highway.parallel_env("paper-n5-lossy"), dropped=True)
    run_episode(env, {"ego_0": lambda o: 3}, seed=4)
    tr = env.trace
    assert np.array_equal(tr.x_m, plain.trace.x_m) and np.array_equal(tr.links, plain.trace.links)
    assert len(plain.trace.attempts) == 0  # (kept only when asked)
    sent, delivered, dropped = tr.counts.sum(axis=0)
    got = tr.attempts[:, 4]
    assert len(tr.attempts) == sent and got.sum() == delivered and (got == 0).sum() == dropped > 0
    assert abs(dropped / sent - 0.3) < 4 * np.sqrt(0.3 * 0.7 / sent)  # the scenario's 30 % i.i.d. loss
    step_of = tr.attempts[:, 0]
    for k in (1, 10, 20):  # what was received in step k lands in step k + 1 (latency 0.1 s < dt)
        ok = tr.attempts[(step_of == k) & (got == 1)]
        landed = tr.links[tr.links[:, 0] == k + 1]
        assert sorted(map(tuple, ok[:, 1:4].tolist())) == sorted(map(tuple, landed[:, 1:4].tolist()))


def test_traffic_replayed_from_fcd_drives_the_recorded_trajectories_again(tmp_path):
    """Export an episode's traffic as FCD, drive a scenario through it: the same lanes, speeds
    within the file's 2 decimals, positions within what that rounding adds up to."""
    env = recorded(marl_highway.parallel_env("paper-n5"))
    run_episode(env, {"ego_0": lambda o: 1}, seed=3)  # (the ego parks at the start)
    source = env.trace
    fcd = write_fcd(source, tmp_path / "sumo.xml")
    replay = recorded(marl_highway.parallel_env("paper-n5", traffic={"policy": "fcd", "fcd_file": str(fcd)}))
    run_episode(replay, {"ego_0": lambda o: 1}, seed=0)
    got, n = replay.trace, len(source.t_s)
    assert len(got.t_s) == n
    assert got.x_m[0, 1:].min() == pytest.approx(40.0)  # the rearmost at traffic.spawn_start_m
    assert (got.lane == source.lane).all()
    assert np.abs(got.v_mps[:, 1:] - source.v_mps[:, 1:]).max() <= 0.006
    drift = np.abs((got.x_m[:, 1:] - got.x_m[0, 1:]) - (source.x_m[:, 1:] - source.x_m[0, 1:]))
    assert (drift <= 0.006 * source.t_s[:, None] + 0.01).all()


def test_bad_fcd_traffic_is_refused_with_the_file_named(tmp_path):
    import scenarios

    with pytest.raises(ValueError, match='traffic.policy = "fcd" needs a traffic.fcd_file'):
        scenarios.load("paper-n5", **{"traffic.policy": "fcd"})
    with pytest.raises(ValueError, match="no such file"):
        marl_highway.parallel_env("paper-n5", traffic={"policy": "fcd", "fcd_file": str(tmp_path / "none.xml")})
    (tmp_path / "junk.xml").write_text("<fcd-export><timestep time='0'>")
    with pytest.raises(ValueError, match="not SUMO floating car data"):
        marl_highway.parallel_env("paper-n5", traffic={"policy": "fcd", "fcd_file": str(tmp_path / "junk.xml")})
    (tmp_path / "few.xml").write_text('<fcd-export><timestep time="0.00"><vehicle id="a" x="5" speed="20" '
                                      'lane="e_1"/></timestep></fcd-export>')
    with pytest.raises(ValueError, match="1 vehicles in its first timestep, fewer than the scenario's 10"):
        marl_highway.parallel_env("paper-n5", traffic={"policy": "fcd", "fcd_file": str(tmp_path / "few.xml")})
    (tmp_path / "nan.xml").write_text('<fcd-export><timestep time="0.00"><vehicle id="a" x="nan" speed="20" '
                                      'lane="e_1"/></timestep></fcd-export>')
    with pytest.raises(ValueError, match=r"nan.xml.*vehicle 'a' at time 0.00: position nan and speed 20.0 must be "
                                         "finite numbers"):
        marl_highway.parallel_env("paper-n5", traffic={"policy": "fcd", "fcd_file": str(tmp_path / "nan.xml")})


def test_gymnasiums_record_video_films_the_single_agent_view(tmp_path):
    import gymnasium as gym
    import imageio.v2 as imageio
    from gymnasium.wrappers import RecordVideo

    env = RecordVideo(gym.make("marl_highway/paper-n5-v0", render_mode="rgb_array"), str(tmp_path / "videos"),
                      episode_trigger=lambda e: True, disable_logger=True)
    env.reset(seed=0)
    steps, done = 0, False
    while not done and steps < 30:
        *_, term, trunc, _ = env.step(3)
        steps, done = steps + 1, term or trunc
    env.close()
    (video,) = (tmp_path / "videos").glob("*.mp4")
    frame = env.unwrapped.render()
    assert imageio.get_reader(video).get_meta_data()["size"] == frame.shape[1::-1]
