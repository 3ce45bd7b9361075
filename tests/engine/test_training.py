"""The compiled run is the PettingZoo env's run, bit for bit (its slow, obvious twin)."""

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from marl_highway import parallel_env
from marl_highway.engine import training
from marl_highway.engine.fields import HighwayParam, pack
from marl_highway.experiments.train import RunSpec, run
from marl_highway.learners import Epsilon


def _same(a, b):
    return type(a) is type(b) and (a == b or (isinstance(a, float) and math.isnan(a) and math.isnan(b)))


def assert_same_rows(expected, got):
    assert len(expected) == len(got)
    for e, g in zip(expected, got):
        assert all(_same(x, y) for x, y in zip(e, g)), (e, g)


CASES = {
    "qlearning-n5": RunSpec("q", "qlearning", "paper-n5", episodes=25, eval_every=10, trace_episodes=(24,)),
    "dyna_q-traced-twice": RunSpec("d", "dyna_q", "paper-n5", episodes=25, eval_every=10, trace_episodes=(0, 24)),
    "sarsa-n10": RunSpec("s", "sarsa", "paper-n10", episodes=25, eval_every=7, trace_episodes=(24,)),
    "redraw": RunSpec("r", "sarsa", "paper-n5", episodes=25, traffic="redraw", eval_every=5),
    "per-episode-q_init": RunSpec("e", "qlearning", "paper-n5", episodes=20, options={
        "q_init": -5.0, "epsilon": Epsilon(0.3, 0.9, "episode")}),
    "continue": RunSpec("c", "sarsa", "paper-n5", episodes=20, overrides={"episode.on_collision": "continue"}),
    "truth-signed": RunSpec("t", "dyna_q", "paper-n5", episodes=20, overrides={
        "comms.model": "ground_truth", "observation.relative_speed": "signed"}),
    "platoon-normalised": RunSpec("p", "qlearning", "paper-n5", episodes=20, overrides={
        "ego.start_speed_mps": 20.0, "traffic.placement": "platoon", "reward.speed_units": "normalised"}),
    "short-range-dead-reckoning": RunSpec("i", "sarsa", "paper-n5", episodes=20, overrides={
        "comms.range_m": 60.0, "comms.max_age_s": 3.0, "comms.dead_reckoning": True}),
    "sensors": RunSpec("j", "sarsa", "paper-n5", episodes=20, overrides={"comms.range_m": 80.0,
                                                                          "comms.sensor_range_m": 30.0}),
    # Episodes cut short with the ego on the road: its rows' last window must not outlive the episode.
    "stalled-short-range": RunSpec("x", "qlearning", "paper-n5", episodes=20, overrides={
        "episode.max_steps": 30, "comms.range_m": 60.0, "comms.max_age_s": 100.0}),
    # Beacons through the air: losses drawn from each episode's network stream, messages in flight.
    "lossy": RunSpec("l", "qlearning", "paper-n5", episodes=25, eval_every=10, trace_episodes=(24,), overrides={
        "comms.model": "bernoulli", "comms.channel.loss": 0.4}),
    "lossy-redraw": RunSpec("m", "dyna_q", "paper-n5", episodes=25, traffic="redraw", eval_every=5, overrides={
        "comms.model": "bernoulli", "comms.channel.loss": 0.3, "comms.latency_s": 1.0}),
    "latency-n10": RunSpec("k", "sarsa", "paper-n10", episodes=20, overrides={
        "comms.model": "ideal", "comms.latency_s": 2.0, "comms.max_age_s": 2.0}),
    "penetration": RunSpec("u", "qlearning", "paper-n10", episodes=25, eval_every=10, overrides={
        "comms.penetration": 0.5, "comms.sensor_range_m": 60.0}),
    "penetration-lossy-redraw": RunSpec("v", "sarsa", "paper-n5", episodes=25, traffic="redraw", eval_every=5,
                                        overrides={"comms.model": "bernoulli", "comms.channel.loss": 0.2,
                                                   "comms.penetration": 0.3, "comms.egos_equipped": False}),
    # The network's measures (age of information, position error), as the study takes them.
    "measured-lossy-redraw": RunSpec("w", "qlearning", "paper-n5", episodes=25, traffic="redraw", eval_every=5,
                                     overrides={"comms.model": "bernoulli", "comms.channel.loss": 0.3,
                                                "comms.latency_s": 1.0, "comms.metrics": True}),
    "measured-direct-penetration": RunSpec("y", "sarsa", "paper-n10", episodes=20, overrides={
        "comms.model": "unit_disk", "comms.range_m": 60.0, "comms.penetration": 0.6, "comms.metrics": True}),
    # Links decided in the run: bursts (Gilbert-Elliott), beacons less often than every step.
    "bursts-short-range": RunSpec("g", "qlearning", "paper-n10", episodes=25, traffic="redraw", eval_every=5,
                                  overrides={"comms.model": "gilbert_elliott", "comms.channel.loss": 0.4,
                                             "comms.channel.burst_length": 4.0, "comms.range_m": 80.0}),
    "bursts-latency-measured": RunSpec("h", "sarsa", "paper-n5", episodes=20, overrides={
        "comms.model": "gilbert_elliott", "comms.channel.loss": 0.3, "comms.latency_s": 1.0, "comms.metrics": True}),
    "beacons-0.5hz": RunSpec("b", "dyna_q", "paper-n5", episodes=20, eval_every=10, overrides={
        "comms.model": "ideal", "comms.beacon_hz": 0.5}),
    "beacons-0.2hz-lossy-measured": RunSpec("a", "qlearning", "paper-n5", episodes=20, traffic="redraw", overrides={
        "comms.model": "bernoulli", "comms.channel.loss": 0.3, "comms.beacon_hz": 0.2, "comms.metrics": True,
        "comms.penetration": 0.7}),
    # Collective perception: each message brings what its sender's sensors see.
    "cpm-measured": RunSpec("c", "sarsa", "paper-n10", episodes=20, traffic="redraw", eval_every=10, overrides={
        "comms.cpm": True, "comms.sensor_range_m": 60.0, "comms.penetration": 0.25, "comms.metrics": True}),
    "cpm-bursts-0.5hz-measured": RunSpec("q", "qlearning", "paper-n5", episodes=20, overrides={
        "comms.model": "gilbert_elliott", "comms.channel.loss": 0.3, "comms.beacon_hz": 0.5, "comms.cpm": True,
        "comms.sensor_range_m": 40.0, "comms.penetration": 0.6, "comms.metrics": True}),
    "nothing-heard": RunSpec("z", "sarsa", "paper-n5", episodes=20, overrides={
        "comms.model": "bernoulli", "comms.channel.loss": 1.0, "comms.sensor_range_m": 60.0}),
}


# Traffic the ego catches up with: as drawn, paper-n5's traffic mostly outruns an ego starting
# from standstill, and a run may meet one state only (seed 5 does, in most cases above).
SLOW = {"traffic.speed_min_mps": 5.0, "traffic.speed_max_mps": 12.0}


@pytest.mark.parametrize("traffic", ["as drawn", "slow"])
@pytest.mark.parametrize("seed", [0, 5])
@pytest.mark.parametrize("case", list(CASES))
def test_the_compiled_run_gives_the_env_runs_bits(case, seed, traffic):
    spec = replace(CASES[case], seed=seed)
    if traffic == "slow":
        spec = replace(spec, overrides={**spec.overrides, **SLOW})
    expected, got = run(spec, engine="env"), run(spec, engine="compiled")
    assert_same_rows(expected["episodes"], got["episodes"])
    assert_same_rows(expected["traces"], got["traces"])
    assert len(expected["traces"]) == sum(r.steps for r in expected["episodes"]
                                          if r.episode - 1 in spec.trace_episodes and r.phase == "train")


def test_a_link_unused_for_forget_after_steps_starts_its_chain_afresh_in_both(monkeypatch):
    """Gilbert-Elliott forgets a link's state after ``forget_after`` calls without a
    message; with it 3, on a short range where pairs part and meet again, the compiled run
    forgets as the channel does."""
    from comms.channels.gilbert_elliott import GilbertElliott

    spec = RunSpec("f", "sarsa", "paper-n10", episodes=15, traffic="redraw", overrides={
        "comms.model": "gilbert_elliott", "comms.channel.loss": 0.3, "comms.channel.burst_length": 20.0,
        "comms.range_m": 40.0, **SLOW})
    expected = run(spec, engine="env")["episodes"]
    assert_same_rows(expected, run(spec, engine="compiled")["episodes"])
    monkeypatch.setattr(GilbertElliott, "forget_after", 3)
    forgetful = run(spec, engine="env")["episodes"]
    assert forgetful != expected  # (forgetting changes the receptions)
    assert_same_rows(forgetful, run(spec, engine="compiled")["episodes"])


def test_collective_perception_changes_what_the_compiled_run_gives_as_it_changes_the_envs():
    spec = replace(CASES["cpm-measured"], seed=1)
    without = replace(spec, overrides={**spec.overrides, "comms.cpm": False})
    with_cpm = run(spec, engine="compiled")["episodes"]
    assert [e.position_error_m for e in with_cpm] != [e.position_error_m for e in run(without)["episodes"]]
    assert_same_rows(run(spec, engine="env")["episodes"], with_cpm)


def test_auto_takes_the_compiled_run_where_it_applies_and_the_env_elsewhere():
    spec = RunSpec("x", "sarsa", "paper-n5", episodes=3, seed=2)
    assert training.unsupported(spec) is None
    jittery = replace(spec, overrides={"comms.model": "bernoulli", "comms.channel.loss": 0.3,
                                       "comms.latency_s": 1.0, "comms.jitter_s": 0.5})
    assert "comms bernoulli" in training.unsupported(jittery)
    assert_same_rows(run(jittery, engine="env")["episodes"], run(jittery)["episodes"])
    with pytest.raises(ValueError, match="does not cover comms bernoulli"):
        run(jittery, engine="compiled")


@pytest.mark.parametrize("change, reason", [
    ({"algorithm": "double_q"}, "algorithm double_q"),
    ({"overrides": {"ego.count": 2}}, "more than one ego"),
    ({"overrides": {"traffic.policy": "idm_mobil"}}, "traffic other than"),
    ({"overrides": {"traffic.speed_change_hz": 0.1}}, "traffic other than"),
    ({"overrides": {"observation.kind": "kinematic"}}, "observations other than"),
    ({"overrides": {"comms.model": "winner_b1"}}, "comms winner_b1 as configured"),
    ({"overrides": {"comms.channel_load": True}}, "comms ideal as configured"),
    ({"overrides": {"comms.latency_s": 0.5, "comms.jitter_s": 0.1}}, "comms ideal as configured"),
])
def test_what_the_compiled_run_does_not_cover_is_named(change, reason):
    assert reason in training.unsupported(replace(RunSpec("x"), **change))


def test_an_unknown_engine_is_refused():
    with pytest.raises(ValueError, match="engine = 'gpu': allowed values are auto, compiled, env"):
        run(RunSpec("x", episodes=1), engine="gpu")


def test_packed_parameters_are_built_by_name_and_refuse_a_missing_one():
    env = parallel_env("paper-n5")
    p = env.step_params
    assert p[HighwayParam.FINISH_M] == env.scenario.road.finish_m and p[HighwayParam.DT_S] == env.scenario.dt_s
    with pytest.raises(ValueError, match=r"missing \['finish_m'"):
        pack(HighwayParam, **{m.name.lower(): 0.0 for m in HighwayParam if m is not HighwayParam.FINISH_M})


def test_greedy_acting_on_an_unseen_state_takes_the_first_action_and_draws_nothing():
    from marl_highway.engine.fields import LearnerParam
    from marl_highway.engine.tabular import act, new_keys

    lp = np.zeros(len(LearnerParam))
    gen = np.random.default_rng(0)
    before = gen.bit_generator.state
    assert act(new_keys(4), np.zeros((4, 6)), np.zeros(1, np.int64), lp, 0, 0, 123, True, gen) == 0
    assert gen.bit_generator.state == before


def test_a_run_that_outgrows_its_table_runs_again_with_more_and_gives_the_same_bits(monkeypatch):
    spec = replace(CASES["platoon-normalised"], algorithm="dyna_q", seed=3, trace_episodes=(19,))
    want = run(spec, engine="compiled")
    monkeypatch.setattr(training, "_rows_needed", [8])  # far fewer rows than the run meets (~100)
    got = run(spec, engine="compiled")
    assert training._rows_needed[0] >= 64  # it ran out, and went again with more, several times
    assert_same_rows(want["episodes"], got["episodes"])
    assert_same_rows(want["traces"], got["traces"])


@settings(max_examples=60, deadline=None)
@given(st.lists(st.integers(0, 2**62), min_size=0, max_size=300), st.integers(0, 2**32 - 1))
def test_the_state_table_numbers_states_in_the_order_first_met(keys, seed):
    """The hash table against a dict: rows in order of first sight, found again, unknown ones -1."""
    from marl_highway.engine.tabular import find, new_keys, row_of

    rng = np.random.default_rng(seed)
    keys = keys + [int(k) for k in rng.choice(keys, 50)] if keys else keys  # keys met again
    table, q, n_rows, ref = new_keys(len(keys) + 1), np.zeros((len(keys) + 1, 3)), np.zeros(1, np.int64), {}
    for k in keys:
        assert row_of(table, k, q, n_rows, 2.5) == ref.setdefault(k, len(ref))
    assert n_rows[0] == len(ref) and (q[:len(ref)] == 2.5).all()
    for k, r in ref.items():
        assert find(table, k) == r
    assert find(table, 2**62 + 1) == -1
