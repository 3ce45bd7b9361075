import numpy as np
import pytest
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test, render_test, seed_test

import marl_highway
from marl_highway.runner import run_episode

ACCEL_L1, DECEL_L1, KEEP_L1, ACCEL_L2, DECEL_L2, KEEP_L2 = range(6)


@pytest.mark.parametrize("scenario", ["paper-n5", "paper-n10", "multi-ego-3"])
def test_pettingzoo_parallel_api(scenario):
    parallel_api_test(marl_highway.parallel_env(scenario), num_cycles=300)


@pytest.mark.parametrize("kind", ["paper", "kinematic"])
def test_pettingzoo_aec_api(kind):
    api_test(marl_highway.env("paper-n5", observation={"kind": kind}), num_cycles=200)


def test_pettingzoo_seed_tests():
    parallel_seed_test(lambda: marl_highway.parallel_env("paper-n5"))
    seed_test(lambda: marl_highway.env("paper-n5"))


def test_pettingzoo_render_test():
    render_test(lambda render_mode: marl_highway.env("paper-n5", render_mode=render_mode))


def test_rgb_frame_shows_the_ego_in_its_own_colour():
    env = marl_highway.parallel_env("paper-n5", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert (frame == np.array([220, 50, 47], dtype=np.uint8)).all(axis=2).any()


def test_agents_and_spaces():
    env = marl_highway.parallel_env("multi-ego-3")
    assert env.possible_agents[:4] == ["ego_0", "ego_1", "ego_2", "veh_0"]
    assert env.possible_agents[-1] == "veh_9"
    assert env.metadata["name"] == "marl_highway_v0"
    for a in env.possible_agents:
        assert env.action_space(a).n == 6
        assert env.observation_space(a) is env.observation_space(a)
        assert list(env.observation_space(a).nvec) == [11] * 4 + [6] * 4
    four = marl_highway.parallel_env("paper-n5", road={"lanes": 4})
    assert four.action_space("ego_0").n == 12 and four.observation_space("ego_0").shape == (16,)


def random_rollout(env, seed, steps=150):
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    trace = []
    for _ in range(steps):
        if not env.agents:
            break
        act = {a: int(rng.integers(6)) for a in env.agents}
        obs, rew, term, trunc, info = env.step(act)
        for a, o in obs.items():
            assert env.observation_space(a).contains(o), (a, o)
        trace.append((sorted(obs.items()) and [o.tolist() for _, o in sorted(obs.items())],
                      sorted(rew.items()), sorted(term.items()), sorted(trunc.items()),
                      sorted((a, sorted(i.items())) for a, i in info.items())))
    return trace


@pytest.mark.parametrize("kind", ["paper", "kinematic"])
def test_multi_step_determinism_and_observations_in_space(kind, far_finish):
    far_finish["episode"].update(on_collision="continue", max_steps=150)
    def make():
        return marl_highway.parallel_env("paper-n10", observation={"kind": kind}, **far_finish)
    a, b = random_rollout(make(), 3), random_rollout(make(), 3)
    assert len(a) == 150 and a == b
    assert random_rollout(make(), 4) != a


def test_reset_without_seed_continues_the_stream():
    env = marl_highway.parallel_env("paper-n5")
    first, _ = env.reset(seed=5)
    second, _ = env.reset()
    again, _ = env.reset(seed=5)
    assert all((first[a] == again[a]).all() for a in first)
    assert any((first[a] != second[a]).any() for a in first)


@pytest.mark.parametrize("scenario", ["paper-n5", "paper-n5-lossy"])
def test_the_step_constants_asked_before_a_reset_deliver_nothing_and_change_no_episode(scenario):
    """What the batch and the training runs read of an env: its choice without its first
    delivery (nothing sent, no table filled), and no reset stood in for."""
    env = marl_highway.parallel_env(scenario)
    assert env.comms_path in ("direct", "beacons") and env.step_params.shape
    assert env.network.metrics.sent == 0 and env.network.table.count.sum() == 0
    with pytest.raises(RuntimeError, match="call reset"):
        env.step({a: KEEP_L1 for a in env.possible_agents})
    fresh = marl_highway.parallel_env(scenario)
    for seed in (3, None):  # (seeded, then on from its stream)
        (obs, info), (fresh_obs, fresh_info) = env.reset(seed=seed), fresh.reset(seed=seed)
        assert info == fresh_info and all((obs[a] == fresh_obs[a]).all() for a in obs)
        assert env.network.metrics.sent == fresh.network.metrics.sent > 0


def test_max_steps_truncates_everyone():
    env = marl_highway.parallel_env("paper-n5", episode={"max_steps": 3}, ego={"start_speed_mps": 0.0})
    env.reset(seed=0)
    for k in range(3):
        _, _, term, trunc, _ = env.step({a: DECEL_L1 for a in env.agents})
    assert all(trunc.values()) and not any(term.values()) and env.agents == []
    with pytest.raises(RuntimeError, match="episode ended"):
        env.step({})


def test_finish_line_terminates_the_ego_and_ends_the_episode():
    env = marl_highway.parallel_env("paper-n5", road={"finish_m": 100.0}, traffic={"placement": "platoon"})
    env.reset(seed=0, options={"initial_state": {"ego_0": {"x": 90.0, "v": 20.0, "lane": 2}}})
    obs, rew, term, trunc, info = env.step({a: KEEP_L2 if a == "ego_0" else KEEP_L1 for a in env.agents})
    assert term["ego_0"] and all(trunc.values())  # the last ego's finish ends the episode for everyone
    assert not any(term[a] for a in term if a != "ego_0")
    assert info["ego_0"]["x"] == pytest.approx(110.0) and env.agents == []


def crash_setup(on_collision):
    env = marl_highway.parallel_env("paper-n5", episode={"on_collision": on_collision})
    state = {"ego_0": {"x": 0.0, "v": 30.0, "lane": 1}, "veh_0": {"x": 20.0, "v": 0.0, "lane": 1}}
    env.reset(seed=0, options={"initial_state": state})
    return env, {a: ACCEL_L1 if a == "ego_0" else DECEL_L1 for a in env.agents}


def test_collision_terminates_with_reward_minus_100():
    env, act = crash_setup("terminate")
    _, rew, term, _, info = env.step(act)
    assert info["ego_0"]["collision"] and info["veh_0"]["collision"]
    assert term["ego_0"] and rew["ego_0"] == -100.0 and env.agents == []


def test_collision_continue_keeps_driving_and_counts():
    env, act = crash_setup("continue")
    _, rew, term, trunc, info = env.step(act)
    assert info["ego_0"]["collision"] and rew["ego_0"] == -100.0 and not term["ego_0"]
    assert "ego_0" in env.agents


def test_eq6_reward_closed_form():
    for units, expect in [("mps", -10.0 * (25.0 - 30.0) ** 2), ("normalised", -10.0 * (5.0 / 30.0) ** 2)]:
        env = marl_highway.parallel_env("paper-n5", reward={"speed_units": units})
        env.reset(seed=0, options={"initial_state": {"ego_0": {"v": 24.0}}})
        _, rew, *_ = env.step({a: ACCEL_L1 if a == "ego_0" else KEEP_L1 if a < "veh_5" else KEEP_L2
                               for a in env.agents})
        assert rew["ego_0"] == pytest.approx(expect)


def test_only_egos_leave_so_multi_ego_episode_goes_on():
    env = marl_highway.parallel_env("multi-ego-3", road={"finish_m": 70.0}, traffic={"placement": "platoon"},
                                    ego={"start_speed_mps": 20.0})
    env.reset(seed=0)
    _, _, term, _, _ = env.step({a: (ACCEL_L1 if a.startswith("ego") else KEEP_L1 if a < "veh_5" else KEEP_L2)
                                 for a in env.agents})
    assert term["ego_0"] and not term["ego_1"]
    assert "ego_0" not in env.agents and "ego_1" in env.agents and "veh_0" in env.agents
    assert env.world.lane[0] == -1  # it left the road


def test_initial_state_places_vehicles_exactly_and_validates():
    env = marl_highway.parallel_env("paper-n5")
    _, info = env.reset(seed=1, options={"initial_state": {"ego_0": {"x": 12.5, "v": 3.0, "lane": 2}}})
    assert info["ego_0"] == {"x": 12.5, "v": 3.0, "lane": 2, "collision": False}
    with pytest.raises(ValueError, match=r"\['v'\] = 40.*allowed range is \[0, 30.0\]"):
        env.reset(options={"initial_state": {"ego_0": {"v": 40.0}}})
    with pytest.raises(ValueError, match=r"\['lane'\] = 3: allowed values are 1 .. 2"):
        env.reset(options={"initial_state": {"ego_0": {"lane": 3}}})
    with pytest.raises(ValueError, match=r"\['lane'\] = True: allowed values are 1 .. 2"):
        env.reset(options={"initial_state": {"ego_0": {"lane": True}}})
    env.reset(seed=np.int64(1))  # numpy's integers are integers
    with pytest.raises(ValueError, match="unknown agent 'car_9'"):
        env.reset(options={"initial_state": {"car_9": {"x": 1.0}}})
    with pytest.raises(ValueError, match="'ego_0' .* and 'veh_0' .* overlap in lane 1"):
        env.reset(options={"initial_state": {"ego_0": {"x": 100.0, "lane": 1},
                                             "veh_0": {"x": 102.0, "lane": 1}}})


def test_a_refused_reset_leaves_the_env_as_it_was():
    env, twin = marl_highway.parallel_env("paper-n5"), marl_highway.parallel_env("paper-n5")
    for e in (env, twin):
        e.reset(seed=3)
        e.step({a: KEEP_L1 for a in e.agents})
    with pytest.raises(ValueError, match="overlap in lane 1"):
        env.reset(seed=9, options={"initial_state": {"ego_0": {"x": 100.0, "lane": 1},
                                                     "veh_0": {"x": 102.0, "lane": 1}}})
    with pytest.raises(ValueError, match="options = 'fast': expected a dict"):
        env.reset(options="fast")
    assert env.steps == twin.steps == 1 and np.array_equal(env.world.x_m, twin.world.x_m)
    for _ in range(3):  # the episode goes on as if the refused resets never happened, and so do the next ones
        a, b = env.step({a: 0 for a in env.agents}), twin.step({a: 0 for a in twin.agents})
        assert all(np.array_equal(a[0][k], b[0][k]) for k in a[0]) and a[1] == b[1]
    assert np.array_equal(env.reset()[0]["ego_0"], twin.reset()[0]["ego_0"])
    assert np.array_equal(env.world.x_m, twin.world.x_m)


def test_bad_actions_are_named():
    env = marl_highway.parallel_env("paper-n5")
    env.reset(seed=0)
    good = {a: KEEP_L1 for a in env.agents}
    with pytest.raises(ValueError, match=r"action for 'veh_2' = 6: allowed values are integers 0 .. 5"):
        env.step({**good, "veh_2": 6})
    with pytest.raises(ValueError, match=r"action for 'ego_0' = -1"):
        env.step({**good, "ego_0": -1})
    with pytest.raises(ValueError, match=r"action for 'ego_0' = 2.5"):
        env.step({**good, "ego_0": 2.5})
    with pytest.raises(ValueError, match="missing action for live agent 'veh_3'"):
        env.step({a: v for a, v in good.items() if a != "veh_3"})
    with pytest.raises(ValueError, match="action given for unknown agent 'bus_1'"):
        env.step({**good, "bus_1": 0})
    with pytest.raises(ValueError, match="render_mode = 'vr'"):
        marl_highway.parallel_env("paper-n5", render_mode="vr")


def test_action_for_a_finished_agent_is_refused():
    env = marl_highway.parallel_env("multi-ego-3", road={"finish_m": 70.0}, traffic={"placement": "platoon"},
                                    ego={"start_speed_mps": 20.0})
    env.reset(seed=0)
    act = {a: (ACCEL_L1 if a.startswith("ego") else KEEP_L1 if a < "veh_5" else KEEP_L2) for a in env.agents}
    env.step(act)
    with pytest.raises(ValueError, match="action given for finished agent 'ego_0'"):
        env.step(act)


def test_runner_drives_every_vehicle():
    env = marl_highway.parallel_env("paper-n5")
    summary = run_episode(env, {"ego_0": lambda obs: ACCEL_L2}, seed=2)
    assert summary.steps > 0 and set(summary.returns) == set(env.possible_agents)
    with pytest.raises(ValueError, match="unknown agents"):
        run_episode(env, {"ego_7": lambda obs: 0})


def test_a_learning_traffic_vehicle_that_crashes_is_terminated_like_an_ego():
    """Under on_collision = "terminate" every vehicle that crashes is done and leaves the road;
    under "continue" it drives on. (A learning traffic vehicle used to drive through the car
    ahead, taking -100 every step.)"""
    def crash(on_collision):
        env = marl_highway.parallel_env("paper-n5", episode={"on_collision": on_collision},
                                        traffic={"placement": "platoon"})
        env.reset(seed=0, options={"initial_state": {"veh_0": {"x": 100.0, "v": 25.0, "lane": 1},
                                                     "veh_1": {"x": 110.0, "v": 0.0, "lane": 1},
                                                     "ego_0": {"x": 0.0, "v": 0.0, "lane": 2}}})
        return env, env.step({a: ACCEL_L1 if a == "veh_0" else DECEL_L2 if a == "ego_0" else KEEP_L1
                              for a in env.agents})

    env, (obs, rew, term, trunc, info) = crash("terminate")
    assert info["veh_0"]["collision"] and term["veh_0"] and rew["veh_0"] == -100.0
    assert "veh_0" not in env.agents and "ego_0" in env.agents
    env, (obs, rew, term, trunc, info) = crash("continue")
    assert info["veh_0"]["collision"] and not term["veh_0"] and "veh_0" in env.agents
