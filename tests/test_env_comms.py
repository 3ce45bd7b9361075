"""The env observes the road through the communication layer."""

import networkx as nx
import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

import marl_highway
import scenarios

# A road without an end: traffic in a platoon (spread traffic would spread over the whole 1000 km).
ENDLESS = {"road": {"finish_m": 1e6, "length_m": 1e6}, "traffic.placement": "platoon",
           "episode": {"on_collision": "continue", "max_steps": 120}}


def rollout(comms, kind="paper", seed=0, scenario="paper-n10"):
    env = marl_highway.parallel_env(scenario, comms=comms, observation={"kind": kind}, **ENDLESS)
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    frames = [np.stack([obs[a] for a in env.possible_agents])]
    while env.agents:
        obs, *_ = env.step({a: int(rng.integers(6)) for a in env.agents})
        frames.append(np.stack([obs[a] for a in env.possible_agents]))
    return np.array(frames)


@pytest.mark.parametrize("kind", ["paper", "kinematic"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_ideal_channel_equals_ground_truth_bit_for_bit(kind, seed):
    truth = rollout({"model": "ground_truth"}, kind, seed)
    ideal = rollout({"model": "ideal"}, kind, seed)
    assert truth.shape[0] == 121 and np.array_equal(truth, ideal)


def test_paper_scenarios_use_the_ideal_channel():
    for name in ("paper-n5", "paper-n10"):
        assert scenarios.load(name).comms.model == "ideal"


@pytest.mark.parametrize("scenario", ["paper-n5-lossy", "paper-n5-bursty", "paper-n5-sensors-only"])
def test_pettingzoo_api_with_comms_on(scenario):
    parallel_api_test(marl_highway.parallel_env(scenario), num_cycles=200)


def test_traffic_meets_the_same_draws_under_every_channel():
    """Scripted traffic redraws its target speeds from a stream of its own, so with the
    same actions of the learner the road evolves alike whatever the channel draws."""
    from marl_highway.runner import ScriptedDriver

    def positions(comms):
        env = marl_highway.parallel_env("paper-n5", comms=comms, traffic={"speed_change_hz": 0.5}, **ENDLESS)
        env.reset(seed=3)
        driver, rng, out = ScriptedDriver(env, {"ego_0"}), np.random.default_rng(0), []
        driver.reset()
        while env.agents:
            env.step({**driver.actions(), "ego_0": int(rng.integers(6))})
            out.append(env.world.x_m.copy())
        return np.array(out)

    truth = positions({"model": "ground_truth"})
    lossy = {"model": "bernoulli", "channel": {"loss": 0.5}, "latency_s": 0.3, "jitter_s": 0.2}
    for comms in ({"model": "ideal"}, lossy):
        assert np.array_equal(positions(comms), truth)


def test_lossy_channel_changes_what_agents_see():
    lossy = {"model": "bernoulli", "channel": {"loss": 0.5}}
    assert not np.array_equal(rollout({"model": "ground_truth"}), rollout(lossy))


def test_unheard_vehicle_is_an_empty_slot_and_sensors_see_it():
    state = {"ego_0": {"x": 100.0, "v": 20.0, "lane": 1}, "veh_0": {"x": 130.0, "v": 10.0, "lane": 1}}
    state.update({f"veh_{k}": {"x": 3000.0 + 40 * k} for k in range(1, 10)})
    deaf = {"model": "bernoulli", "channel": {"loss": 1.0}}
    for comms, d1 in [(deaf, 10), ({**deaf, "sensor_range_m": 40.0}, 3)]:
        env = marl_highway.parallel_env("paper-n5", comms=comms)
        obs, _ = env.reset(seed=0, options={"initial_state": state})
        assert obs["ego_0"][0] == d1


def test_latency_shows_an_old_position_and_dead_reckoning_extrapolates():
    state = {"ego_0": {"x": 100.0, "v": 0.0, "lane": 1}, "veh_0": {"x": 130.0, "v": 10.0, "lane": 1}}
    state.update({f"veh_{k}": {"x": 3000.0 + 40 * k} for k in range(1, 10)})
    keep = {a: (1 if a == "ego_0" else 2 if int(a.split("_")[1]) < 5 else 5)
            for a in marl_highway.parallel_env("paper-n5").possible_agents}
    seen = {}
    for dr in (False, True):
        env = marl_highway.parallel_env("paper-n5", comms={"model": "ideal", "latency_s": 2.0,
                                                           "dead_reckoning": dr}, observation={"kind": "kinematic"})
        env.reset(seed=0, options={"initial_state": state})
        for _ in range(3):
            obs, *_ = env.step(keep)
        table = env.neighbour_table("ego_0")
        assert table["veh_0"]["age"] == pytest.approx(2.0) and table["veh_0"]["x"] == pytest.approx(140.0)
        seen[dr] = obs["ego_0"][0]  # lane 1 front dx [m]; truth is 160 - 100 = 60
    assert seen[False] == pytest.approx(40.0) and seen[True] == pytest.approx(60.0)


def test_neighbour_table_graph_and_stats():
    env = marl_highway.parallel_env("paper-n5-lossy", comms={"metrics": True})
    env.reset(seed=3)
    for _ in range(5):
        env.step({a: (2 if env.possible_agents.index(a) <= 5 else 5) for a in env.agents})
    table = env.neighbour_table("ego_0")
    assert table and all(e["age"] >= 0.1 - 1e-9 for e in table.values())
    assert set(table) <= set(env.possible_agents) - {"ego_0"}
    g = env.comm_graph()
    assert isinstance(g, nx.DiGraph) and all("distance" in d and "latency" in d for *_, d in g.edges(data=True))
    stats = env.comm_stats()
    assert stats["sent"] == stats["delivered"] + stats["dropped"]
    assert 0.55 < stats["delivery_ratio"] < 0.85 and stats["aoi_mean_s"] >= 1.0
    truth = marl_highway.parallel_env("paper-n5", comms={"model": "ground_truth"})
    truth.reset(seed=0)
    with pytest.raises(RuntimeError, match="ground_truth"):
        truth.neighbour_table("ego_0")


@pytest.mark.parametrize("comms, message", [
    ({"model": "bernoulli", "channel": {"loss": 1.5}},
     r"comms\.channel\.loss = 1\.5: allowed range is \[0\.0, 1\.0\]$"),
    ({"range_m": -1.0}, r"comms\.range_m = -1\.0: allowed range"),
    ({"latency_s": -0.1}, r"comms\.latency_s = -0\.1: allowed range"),
    ({"beacon_hz": 0.0}, r"comms\.beacon_hz = 0\.0: allowed range"),
    ({"model": "smoke-signals"}, r"comms\.model = 'smoke-signals': allowed values are ground_truth, ideal"),
    ({"model": "unit_disk"}, r"comms\.range_m = inf: the unit_disk model needs a finite range"),
    ({"model": "gilbert_elliott", "channel": {"loss": 1.0}},
     r"comms\.channel\.loss = 1\.0: Gilbert-Elliott needs a mean loss below 1"),
    ({"model": "ideal", "channel": {"loss": 0.3}},
     r"comms\.channel\.loss = 0\.3: model 'ideal' has no parameter 'loss'; it has no parameters"),
    ({"model": "bernoulli", "channel": {"burst_length": 4.0}},
     r"comms\.channel\.burst_length = 4\.0: model 'bernoulli' has no parameter 'burst_length'; its parameters "
     r"are loss"),
    ({"model": "winner_b1", "channel": {"tx_power_dbm": "high"}},
     r"comms\.channel\.tx_power_dbm = 'high': expected a number"),
    ({"model": "bernoulli", "channel": {"range_m": 10.0}}, r"comms\.channel\.range_m = 10\.0: the range cuts off"),
    ({"model": "ground_truth", "channel": {"loss": 0.1}},
     r"comms\.channel = \{'loss': 0\.1\}: comms\.model = 'ground_truth' has no channel"),
    ({"model": "bernoulli", "channel": 0.3}, r"comms\.channel = 0\.3: expected a table"),
    ({"colour": "blue"}, r"unknown key comms\.colour"),
])
def test_bad_comms_config_is_named(comms, message):
    with pytest.raises(ValueError, match=message):
        marl_highway.parallel_env("paper-n5", comms=comms)


def test_same_seed_same_observations_through_a_lossy_channel():
    a = rollout({"model": "gilbert_elliott", "channel": {"loss": 0.4, "burst_length": 3.0}}, seed=4)
    b = rollout({"model": "gilbert_elliott", "channel": {"loss": 0.4, "burst_length": 3.0}}, seed=4)
    assert np.array_equal(a, b)


@pytest.mark.parametrize("scenario, overrides", [
    ("paper-n5", {}), ("paper-n10", {"comms": {"model": "ground_truth"}}), ("multi-ego-3", {}),
    ("paper-n5", {"comms": {"model": "unit_disk", "range_m": 60.0, "sensor_range_m": 20.0}}),
    ("paper-n5-lossy", {}), ("paper-n10", {"comms": {"model": "unit_disk", "range_m": 80.0, "latency_s": 1.5}}),
    ("paper-n5", {"comms": {"model": "bernoulli", "channel": {"loss": 0.4}, "latency_s": 2.5, "max_age_s": 4.0}}),
    ("scale-100", {})])
def test_the_fused_step_is_the_step_of_its_parts(scenario, overrides):
    """The compiled step that also delivers beacons and observes gives what the separate
    network step and observation give, also when a table row fills mid-episode."""
    from marl_highway.engine.fields import Comms, HighwayParam

    def run(fused):
        env = marl_highway.parallel_env(scenario, episode={"on_collision": "continue", "max_steps": 60}, **overrides)
        env.reset(seed=2)
        if env.network is not None:  # a table with room for one sender: rows fill and grow while driving
            t = env.network.table
            t.data, t.count[:] = np.zeros((env.world.n, 1, t.data.shape[2])), 0  # (the network notices)
        if not fused:
            env._params[HighwayParam.COMMS] = env._mode = Comms.OUTSIDE
        rng = np.random.default_rng(0)
        out = []
        while env.agents:
            obs, rew, term, trunc, info = env.step({a: int(rng.integers(0, env.n_actions)) for a in env.agents})
            links = [a.tolist() for a in env.network.last_links] if env.network is not None else None
            out.append((sorted((a, o.tolist()) for a, o in obs.items()), sorted(rew.items()), sorted(term.items()),
                        env.comm_stats(), links))
        return out

    fused, parts = run(True), run(False)
    assert fused == parts and len(fused) > 10


def test_penetration_draws_who_has_v2x_per_episode_and_the_others_neither_send_nor_receive():
    from scipy import stats

    env = marl_highway.parallel_env("paper-n10", comms={"penetration": 0.4, "sensor_range_m": 30.0})
    counts, n_traffic = [], len(env.possible_agents) - 1
    for episode in range(60):
        env.reset(seed=7 if episode == 0 else None)
        counts.append(int(env.equipped[1:].sum()))
        assert env.equipped[0]  # the ego is equipped (comms.egos_equipped)
    # Binomial(20, 0.4) per episode: the total over 60 episodes within its two-sided 99.9 % band.
    assert stats.binomtest(sum(counts), 60 * n_traffic, 0.4).pvalue > 1e-3
    env.reset(seed=3)
    first = env.equipped.copy()
    deaf = np.flatnonzero(~env.equipped)
    for _ in range(5):
        env.step({a: 2 for a in env.agents})
    for i, agent in enumerate(env.possible_agents):
        heard = set(env.neighbour_table(agent)) if agent in env.agents else set()
        if not env.equipped[i]:
            assert heard == set()  # deaf
        assert not heard & {env.possible_agents[j] for j in deaf}  # and silent
    assert env.comm_stats()["equipped_share"] == pytest.approx(first.mean())
    env.reset(seed=3)
    assert np.array_equal(env.equipped, first)  # reproducible from the seed
    # Penetration 1 draws nothing: the other streams, and so the episode, are as without the option.
    a, b = marl_highway.parallel_env("paper-n5"), marl_highway.parallel_env("paper-n5", comms={"penetration": 1.0})
    assert all(np.array_equal(x, y) for x, y in zip(a.reset(seed=1)[0].values(), b.reset(seed=1)[0].values()))


def test_unequipped_egos_and_what_sensors_still_see():
    env = marl_highway.parallel_env("paper-n5", comms={"penetration": 0.0, "egos_equipped": False,
                                                       "sensor_range_m": 1e4})
    truth = marl_highway.parallel_env("paper-n5", comms={"model": "ground_truth"})
    obs, ref = env.reset(seed=2)[0], truth.reset(seed=2)[0]
    assert not env.equipped.any() and all(np.array_equal(obs[a], ref[a]) for a in obs)  # sensors see all
    with pytest.raises(ValueError, match=r"comms\.penetration = 1\.5: allowed range is \[0\.0, 1\.0\]"):
        marl_highway.parallel_env("paper-n5", comms={"penetration": 1.5})


def test_the_config_offers_every_channel_model_and_passes_each_parameter_through():
    """Models and their parameters are declared once, by the channel classes: the scenario's
    choices are comms.MODELS, and every field of every model reaches the env's channel."""
    import dataclasses

    import comms
    from scenarios import Comms

    model = next(f for f in dataclasses.fields(Comms) if f.name == "model")
    assert model.metadata["choices"]() == ("ground_truth", *comms.MODELS)
    assert set(comms.MODELS) == set(comms.channels.CHANNELS)
    for name, cls in comms.channels.CHANNELS.items():
        for f in dataclasses.fields(cls):
            lo, hi = f.metadata["range"]
            if f.name == "range_m" or lo == hi:
                continue
            for value in (f.default + 0.1 * (hi - f.default), f.default - 0.1 * (f.default - lo)):
                try:
                    cls(**{f.name: value}, range_m=250.0)
                except ValueError:
                    continue  # (a value that another field's bound rules out: try the other side)
                env = marl_highway.parallel_env("paper-n5", comms={"model": name, "range_m": 250.0,
                                                                   "channel": {f.name: value}})
                env.reset(seed=0)
                assert getattr(env.network.channel, f.name) == value, (name, f.name)
                assert isinstance(env.network.channel, cls)
                break
            else:
                raise AssertionError(f"no value tried for {name}.{f.name}")


@pytest.mark.parametrize("make", [
    lambda: marl_highway.parallel_env("paper-n5", comms={"model": "ground_truth"}),
    lambda: marl_highway.parallel_env("paper-n5"),  # ideal: delivered inside the step, its links deferred
    lambda: marl_highway.parallel_env("paper-n5-lossy"),  # through the air
    lambda: marl_highway.parallel_env("paper-n5", comms={"model": "winner_b1"}),  # the network's own step
    lambda: marl_highway.single_agent_env("paper-n5"),
    lambda: marl_highway.vector_env("paper-n5", 4, threads=2)],
    ids=["truth", "ideal", "through-the-air", "network-step", "single-agent", "vector-2-threads"])
def test_an_env_let_go_of_is_freed_at_once_not_by_a_collection_of_cycles(make):
    """Nothing an env, its network or its table hold refers back to them (a bound method
    kept as a callback would): so an env with a big network gives its memory back when
    dropped, and makes no work for the cyclic garbage collector."""
    import gc
    import weakref

    def drive():
        env = make()
        env.reset(seed=0)
        for _ in range(5):
            if hasattr(env, "num_envs"):
                env.step(env.action_space.sample())
            elif hasattr(env, "possible_agents"):
                env.step({a: 2 for a in env.agents})
            else:
                env.step(2)
        base = env.unwrapped if hasattr(env, "possible_agents") else env
        refs = [weakref.ref(base)] + ([weakref.ref(base.network)] if getattr(base, "network", None) else [])
        env.close()
        return refs

    drive()  # (compiled and cached first)
    gc.collect()
    gc.disable()
    try:
        refs = drive()
        assert all(r() is None for r in refs)
    finally:
        gc.enable()
