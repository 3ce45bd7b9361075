"""The input boundary, fuzzed: every scenario dict, --set string and action dict gives a
valid run or one clear error (ValueError), never another exception."""

import dataclasses
import math
import os

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import marl_highway
import scenarios

FIELDS = sorted(f"{section}.{f.name}" for section, cls in scenarios.SECTIONS.items()
                for f in dataclasses.fields(cls)) + ["dt_s", "name", "nosuch.field", "road", "road.lanes.x"]
NONSENSE = st.one_of(st.integers(-10, 10**6), st.floats(allow_nan=True, allow_infinity=True), st.booleans(),
                     st.text(max_size=12), st.none(), st.lists(st.integers(0, 3), max_size=3))
PLAUSIBLE = st.one_of(st.integers(0, 12), st.floats(0.0, 60.0), st.booleans(),
                      st.sampled_from(["paper", "kinematic", "ideal", "bernoulli", "ground_truth", "spread", "platoon",
                                       "continue", "terminate", "normalised", "signed", "idm_mobil"]))
VALUES = st.one_of(NONSENSE, PLAUSIBLE, PLAUSIBLE, PLAUSIBLE)  # mostly what a user might try, some of it valid
FUZZ = settings(max_examples=int(os.environ.get("FUZZ_EXAMPLES", 60)), deadline=None,
                suppress_health_check=[HealthCheck.too_slow])


def _runs_a_little(sc) -> None:
    if sc.n_vehicles > 200:
        return
    env = marl_highway.parallel_env(sc)
    env.reset(seed=0)
    for _ in range(3):
        if not env.agents:
            break
        env.step({a: 0 for a in env.agents})


@FUZZ
@given(st.dictionaries(st.sampled_from(FIELDS), VALUES, max_size=3))
def test_scenario_overrides_give_a_scenario_or_one_clear_error(overrides):
    try:
        sc = scenarios.load("paper-n5", **overrides)
    except ValueError:
        return
    _runs_a_little(sc)


@FUZZ
@given(st.lists(st.text(alphabet="abcdeglmnoprstuvx_.=,0123456789-", max_size=30), max_size=3))
def test_set_strings_give_overrides_or_one_clear_error(pairs):
    try:
        sc = scenarios.load("paper-n5", **scenarios.parse_sets(pairs))
    except ValueError:
        return
    _runs_a_little(sc)


ENV = marl_highway.parallel_env("multi-ego-3")
ACTION_VALUES = st.one_of(st.integers(0, 5), st.integers(0, 5), st.integers(-3, 9), st.floats(allow_nan=True),
                          st.booleans(), st.text(max_size=3), st.none(), st.just(np.int64(2)),
                          st.just(np.array([1, 2])), st.just(np.float64(1.0)))


@FUZZ
@given(st.dictionaries(st.sampled_from(ENV.possible_agents + ["car_1", ""]), ACTION_VALUES, max_size=14),
       st.booleans())
def test_action_dicts_step_or_give_one_clear_error(actions, complete):
    ENV.reset(seed=1)
    if complete:  # every live agent given, the fuzzed values on top
        actions = {**{a: 2 for a in ENV.agents}, **actions}
    try:
        obs, rew, *_ = ENV.step(actions)
    except ValueError:
        return
    assert all(math.isfinite(r) for r in rew.values())
