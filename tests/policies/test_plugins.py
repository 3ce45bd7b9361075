"""Traffic policies are plug-ins: one registered class, named by traffic.policy, held to the protocol."""

import numpy as np
import pytest

import marl_highway
import scenarios
from marl_highway.policies import POLICIES, register
from marl_highway.runner import run_episode
from scenarios.config import TRAFFIC_POLICIES

KEEP = 2  # Table I: lane 1, maintain speed


@register("test_keep_lane_1")
class KeepLaneOne:
    """A policy as a newcomer writes one: every vehicle keeps its speed in lane 1."""

    def __init__(self, scenario):
        self.n_lanes = scenario.road.lanes

    def reset(self, world, vehicles, rng):
        pass

    def act(self, world, vehicles):
        return np.full(vehicles.size, KEEP, dtype=np.int64)


def test_the_config_offers_exactly_the_registered_policies():
    assert set(TRAFFIC_POLICIES) == set(POLICIES) and "test_keep_lane_1" in POLICIES
    with pytest.raises(ValueError, match=r"traffic\.policy = 'teleport': allowed values are random_speed, "
                                         r"idm_mobil, fcd, test_keep_lane_1"):
        scenarios.load("paper-n5", **{"traffic.policy": "teleport"})


def test_a_registered_policy_drives_the_traffic():
    env = marl_highway.parallel_env("paper-n5", traffic={"policy": "test_keep_lane_1"})
    lanes = []
    run_episode(env, {"ego_0": lambda obs: KEEP}, seed=3, on_step=lambda *_: lanes.append(env.world.lane[1:].copy()))
    assert lanes and all((lane <= 0).all() for lane in lanes)  # all in lane 1 (index 0) from the first step, or gone
