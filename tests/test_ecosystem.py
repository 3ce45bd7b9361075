"""The env among the libraries users bring: SuperSuit vector envs and RLlib's PettingZoo wrapper."""

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

import marl_highway
from marl_highway.wrappers import black_death, scripted_others

ss = pytest.importorskip("supersuit")  # both are in the test extra; importorskip keeps the reason clear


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


def test_rllib_parallel_pettingzoo_env_contract():
    pz = pytest.importorskip("ray.rllib.env.wrappers.pettingzoo_env")
    raw = marl_highway.parallel_env("multi-ego-3")
    env = pz.ParallelPettingZooEnv(raw)
    assert set(env.observation_space.spaces) == set(raw.possible_agents)
    assert all(env.observation_space[a] is raw.observation_space(a) for a in raw.possible_agents)
    assert all(env.action_space[a] is raw.action_space(a) for a in raw.possible_agents)
    obs, infos = env.reset(seed=4)
    assert set(obs) == set(raw.possible_agents)
    previous, seen_removal = obs, False
    for _ in range(2000):
        live = list(raw.agents)
        obs, rew, term, trunc, infos = env.step({a: 0 for a in live})  # accelerate in lane 1: egos end fast
        assert obs is not previous and set(obs) == set(live) == set(rew) == set(infos)
        assert set(term) == set(trunc) == set(live) | {"__all__"}
        for a in live:
            assert obs[a] is not previous.get(a)  # fresh arrays: keeping one never sees it change
            assert env.observation_space[a].contains(obs[a])
        gone = {a for a in live if term[a] or trunc[a]}
        seen_removal |= bool(gone) and not (term["__all__"] or trunc["__all__"])
        if term["__all__"] or trunc["__all__"]:
            break
        assert set(raw.agents) == set(live) - gone  # done agents are removed, the others stay
        previous = obs
    assert trunc["__all__"] and raw.agents == []  # the end is seen through the wrapper's all()
    assert seen_removal  # some ego left before the others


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
