"""Observation kinds are plug-ins: one registered class, and every env path takes it."""

import copy

import numpy as np
import pytest
from gymnasium import spaces
from numba import njit
from pettingzoo.test import parallel_api_test

import marl_highway
import scenarios
from marl_highway.observations import KINDS, ObservationKind, register
from scenarios.config import OBSERVATION_KINDS


@njit(cache=False)
def _gaps(dx, x_max, out):
    for r in range(dx.shape[0]):
        for s in range(dx.shape[1]):
            out[r, s] = min(abs(dx[r, s]), x_max)


@register("test_gaps")
class Gaps(ObservationKind):
    """A kind as a newcomer writes one: the distance to each slot vehicle, capped at x_max."""

    def __init__(self, scenario):
        super().__init__(scenario)
        self.space = spaces.Box(0.0, self.cfg.x_max_m, (self.n_slots,), dtype=np.float32)

    def encode(self, own_v_mps, own_lane, s):
        out = np.empty((own_v_mps.size, self.width), dtype=np.float32)
        _gaps(s.dx_m, self.cfg.x_max_m, out)
        return out


def test_the_config_offers_exactly_the_registered_kinds():
    assert set(OBSERVATION_KINDS) == set(KINDS) and {"paper", "kinematic", "test_gaps"} <= set(KINDS)
    with pytest.raises(ValueError, match=r"observation\.kind = 'nope': allowed values are paper, .*test_gaps"):
        scenarios.load("paper-n5", **{"observation.kind": "nope"})


@pytest.mark.parametrize("comms", [{"model": "ground_truth"}, {"model": "ideal"},
                                   {"model": "bernoulli", "channel": {"loss": 0.3}, "sensor_range_m": 20.0}])
def test_a_registered_kind_runs_through_the_env_and_its_api_tests(comms):
    env = marl_highway.parallel_env("paper-n5", observation={"kind": "test_gaps"}, comms=comms)
    parallel_api_test(env, num_cycles=30)
    obs, _ = env.reset(seed=1, options={"initial_state": {"ego_0": {"x": 10.0, "lane": 1},
                                                          "veh_0": {"x": 60.0, "lane": 1}}})
    assert obs["ego_0"].dtype == np.float32 and obs["ego_0"].shape == (4,)
    if comms["model"] == "ground_truth":  # lane 1 front: 50 m ahead; nobody behind: capped at x_max
        assert obs["ego_0"][0] == 50.0 and obs["ego_0"][1] == 100.0


def test_a_kind_the_compiled_step_does_not_make_is_observed_after_it():
    env = marl_highway.parallel_env("paper-n5", observation={"kind": "test_gaps"}, comms={"model": "ideal"})
    assert env.comms_path == "network" and not env.observation_kind.in_step
    assert marl_highway.parallel_env("paper-n5", comms={"model": "ideal"}).comms_path == "direct"


def test_spaces_are_copies_per_agent():
    env = marl_highway.parallel_env("paper-n5", observation={"kind": "kinematic"})
    a, b = env.observation_space("ego_0"), env.observation_space("veh_0")
    assert a is not b and a == b == copy.deepcopy(a)
    assert a.low is not b.low
