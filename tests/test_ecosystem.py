"""The env among the libraries users bring: SuperSuit vector envs, Gymnasium and SB3's conventions
(RLlib's wrapper: tests/rllib, in a venv of its own)."""

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test
import supersuit as ss

import marl_highway
from marl_highway.wrappers import black_death, scripted_others



@pytest.mark.parametrize("kind", ["paper", "kinematic"])
def test_black_death_keeps_every_agent_until_the_episode_ends(kind):
    env = black_death(marl_highway.parallel_env("multi-ego-3", observation={"kind": kind}))
    parallel_api_test(env, num_cycles=300)
    env = black_death(marl_highway.parallel_env("multi-ego-3", observation={"kind": kind},
                                                episode={"on_collision": "terminate"}))
    obs, _ = env.reset(seed=0)
    space = env.observation_space("ego_0")
    zero = np.clip(np.zeros_like(obs["ego_0"]), space.low, space.high) if kind == "kinematic" else \
        np.zeros_like(obs["ego_0"])  # the dead observation is zeros, clipped into the space
    dead: set[str] = set()
    while env.agents:
        assert env.agents == env.possible_agents
        obs, rew, term, trunc, info = env.step({a: 0 for a in env.agents})  # everyone accelerates in lane 1
        assert set(obs) == set(env.possible_agents)
        for a in dead:
            assert (obs[a] == zero).all() and rew[a] == 0.0 and info[a] == {}
        dead |= {a for a in env.unwrapped.possible_agents if a not in env.unwrapped.agents}
    assert all(term[a] or trunc[a] for a in term) and dead  # an ego crashed or finished before the end


@pytest.mark.parametrize("kind", ["paper", "kinematic"])
def test_supersuit_vector_envs_step_and_reset_on_their_own(kind):
    env = black_death(marl_highway.parallel_env("paper-n5", observation={"kind": kind}, episode={"max_steps": 25}))
    vec = ss.pettingzoo_env_to_vec_env_v1(env)
    assert vec.num_envs == 11 and vec.observation_space == env.observation_space("ego_0")
    vec = ss.concat_vec_envs_v1(vec, 2, num_cpus=0, base_class="gymnasium")
    obs, infos = vec.reset(seed=3)
    assert obs.shape == (22, *env.observation_space("ego_0").shape) and len(infos) == 22
    rng = np.random.default_rng(0)
    episodes_ended = 0
    for _ in range(60):
        obs, rew, term, trunc, infos = vec.step(rng.integers(0, 6, 22))
        assert obs.shape[0] == rew.shape[0] == 22 and all(env.observation_space("ego_0").contains(o) for o in obs)
        episodes_ended += int((term | trunc).reshape(2, 11).all(axis=1).sum())  # a copy's agents all end at once
        assert not ((term | trunc).reshape(2, 11).any(axis=1) & ~(term | trunc).reshape(2, 11).all(axis=1)).any()
    assert episodes_ended >= 4  # every 25 steps at the latest, each copy resets by itself


def test_scripted_others_is_a_parallel_env_of_the_learners_only():
    raw = marl_highway.parallel_env("multi-ego-3-idm")
    env = scripted_others(raw, ["ego_2", "ego_0", "veh_4"])
    assert env.possible_agents == ["ego_0", "ego_2", "veh_4"]
    parallel_api_test(env, num_cycles=300)
    obs, _ = env.reset(seed=1)
    assert set(obs) == {"ego_0", "ego_2", "veh_4"}
    with pytest.raises(ValueError, match="'veh_1', which is scripted here"):
        env.step({"ego_0": 0, "ego_2": 0, "veh_4": 0, "veh_1": 0})
    with pytest.raises(ValueError, match="unknown: \\['veh_99'\\]"):
        scripted_others(raw, ["veh_99"])


def test_gymnasium_ids_for_every_scenario_and_make_vec_through_the_batched_engine():
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env

    import scenarios

    ids = [f"marl_highway/{name}-v0" for name in scenarios.names()]
    assert all(i in gym.registry for i in ids)
    env = gym.make("marl_highway/paper-n5-v0", render_mode="rgb_array")
    assert env.spec.id == "marl_highway/paper-n5-v0" and env.unwrapped.scenario.name == "paper-n5"
    check_env(env.unwrapped)
    vec = gym.make_vec("marl_highway/paper-n5-v0", num_envs=3, vectorization_mode="vector_entry_point")
    obs, _ = vec.reset(seed=0)
    assert type(vec).__name__ == "HighwayVectorEnv" and obs.shape == (3, 8)
    assert gym.make_vec("marl_highway/paper-n5-idm-v0", num_envs=2, vectorization_mode="sync").reset(seed=0)[0].shape \
        == (2, 8)  # what the batched engine does not cover vectorises the usual way


def test_pettingzoo_conventions_max_cycles_versioned_module_action_meanings_and_state_space():
    from pettingzoo.test import max_cycles_test

    from marl_highway import highway_v0

    max_cycles_test(highway_v0)
    env = highway_v0.parallel_env("paper-n5", max_cycles=4)
    env.reset(seed=0)
    steps = 0
    while env.agents:
        env.step({a: 2 for a in env.agents})
        steps += 1
        assert env.state_space.contains(env.state())
    assert steps == 4 and env.get_action_meanings()[3] == "lane 2: accelerate" and len(env.action_meanings) == 6


def test_a_live_env_pickles_and_steps_on_with_the_same_bits():
    import pickle

    for scenario in ("paper-n5", "paper-n5-lossy", "paper-n5-bursty", "paper-n5-idm"):
        overrides = {"comms.metrics": True} if scenario == "paper-n5" else {}  # the general path, metrics on
        env = marl_highway.parallel_env(scenario, **overrides)
        env.reset(seed=1)
        rng = np.random.default_rng(0)
        for _ in range(3):
            env.step({a: int(rng.integers(6)) for a in env.agents})
        twin = pickle.loads(pickle.dumps(env))
        links = zip(env.network.last_links, twin.network.last_links)  # (worked out when asked: from what pickled)
        assert all(np.array_equal(a, b) for a, b in links) and env.network.last_links[0].size, scenario
        for _ in range(25):
            if not env.agents:
                break
            acts = {a: int(rng.integers(6)) for a in env.agents}
            a, b = env.step(acts), twin.step(acts)
            assert all(np.array_equal(a[0][k], b[0][k]) for k in a[0]) and a[1:] == b[1:], scenario
        assert env.comm_stats() == twin.comm_stats()


def test_the_single_agent_view_reports_success_for_sb3():
    env = marl_highway.single_agent_env("paper-n5", **{"ego.start_speed_mps": 30.0, "ego.start_lane": 2})
    env.reset(seed=0)
    done, info = False, {}
    while not done:
        _, _, term, trunc, info = env.step(5)  # maintain speed in lane 2
        done = term or trunc
    assert info["is_success"] == (info["x"] >= 1000.0 and not info["collision"])


def test_highway_env_habits_a_config_dict_and_a_read_only_config_view():
    env = marl_highway.parallel_env("paper-n5", config={"traffic": {"n_per_lane": 3}, "episode": {"max_steps": 9}})
    assert len(env.possible_agents) == 7 and env.config["episode"]["max_steps"] == 9
    with pytest.raises(TypeError):
        env.config["traffic"]["n_per_lane"] = 50  # a view, not a way to change a running env
    with pytest.raises(ValueError, match=r"traffic\.n_per_lane = -1: allowed range"):
        marl_highway.parallel_env("paper-n5", config={"traffic": {"n_per_lane": -1}})
    with pytest.raises(ValueError, match="config = 3: expected a dict"):
        marl_highway.parallel_env("paper-n5", config=3)
    single = marl_highway.single_agent_env("paper-n5", config={"traffic": {"n_per_lane": 2}})
    assert single.unwrapped.config["traffic"]["n_per_lane"] == 2


def test_action_masks_in_infos_mark_every_action_legal_and_every_one_is_accepted():
    """PettingZoo's convention: ``infos[agent]["action_mask"]``, int8 over the Discrete actions.
    Every action is legal in this env: each is accepted from every lane, and moves one lane a
    step towards the lane it names."""
    assert "action_mask" not in marl_highway.parallel_env("paper-n5").reset(seed=0)[1]["ego_0"]  # asked for
    env = marl_highway.parallel_env("paper-n5", action_masks=True, road={"lanes": 3}, comms={"model": "ground_truth"})
    obs, infos = env.reset(seed=0)
    for a in env.agents:
        mask = infos[a]["action_mask"]
        assert mask.dtype == np.int8 and mask.tolist() == [1] * 9 and not mask.flags.writeable
        assert env.action_mask(a) is mask
    for start in (1, 2, 3):
        for action in range(9):
            env.reset(seed=0, options={"initial_state": {"ego_0": {"x": 0.0, "v": 20.0, "lane": start}}})
            *_, infos = env.step({a: action if a == "ego_0" else 2 for a in env.agents})
            target = action // 3 + 1
            assert infos["ego_0"]["lane"] == start + (target > start) - (target < start)
            assert infos["ego_0"]["action_mask"].tolist() == [1] * 9
    with pytest.raises(ValueError, match="agent 'veh_99': unknown"):
        env.action_mask("veh_99")
    single = marl_highway.single_agent_env("paper-n5", action_masks=True)
    _, info = single.reset(seed=0)
    assert single.action_masks().tolist() == info["action_mask"].tolist() == [1] * 6
