import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import marl_highway


@pytest.mark.parametrize("kwargs", [{}, {"observation": {"kind": "kinematic"}},
                                    {"scenario": "multi-ego-3", "agent": "ego_1"},
                                    {"scenario": "paper-n5-lossy", "agent": "veh_3", "episode": {"max_steps": 50}}])
def test_passes_gymnasium_env_checker(kwargs):
    env = marl_highway.single_agent_env(**kwargs)
    check_env(env, skip_render_check=True)


def test_one_vehicle_drives_and_the_rest_are_scripted():
    env = marl_highway.single_agent_env("paper-n5")
    obs, info = env.reset(seed=3)
    assert env.observation_space.contains(obs) and info["x"] == 0.0
    total, done = 0.0, False
    while not done:
        obs, r, term, trunc, info = env.step(3)  # lane 2, accelerate
        total += r
        done = term or trunc
    assert info["collision"] or info["x"] >= 1000.0
    a = marl_highway.single_agent_env("paper-n5")
    b = marl_highway.single_agent_env("paper-n5")
    assert np.array_equal(a.reset(seed=9)[0], b.reset(seed=9)[0])


def test_unknown_agent_is_refused():
    with pytest.raises(ValueError, match="agent = 'ego_7'"):
        marl_highway.single_agent_env("paper-n5", agent="ego_7")


def test_the_single_agent_view_takes_integer_actions_only():
    env = marl_highway.single_agent_env("paper-n5")
    env.reset(seed=0)
    env.step(np.int64(2))
    env.step(np.array(2))
    for bad in (2.7, True, "2", np.array([2, 3])):
        with pytest.raises(ValueError, match="allowed values are integers 0 .. 5"):
            env.step(bad)
