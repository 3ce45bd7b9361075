import dataclasses

import pytest

import scenarios
from scenarios import Scenario


def test_builtin_scenarios_load_and_validate():
    assert {"paper-n5", "paper-n10"} <= set(scenarios.names())
    for name in scenarios.names():
        sc = scenarios.load(name)
        assert sc.name == name
    assert scenarios.load("paper-n5").traffic.n_per_lane == 5
    assert scenarios.load("paper-n10").traffic.n_per_lane == 10
    assert scenarios.load("paper-n5").n_vehicles == 11


def test_configs_are_frozen():
    sc = scenarios.load("paper-n5")
    with pytest.raises(dataclasses.FrozenInstanceError):
        sc.dt_s = 0.5


@pytest.mark.parametrize("overrides, message", [
    ({"traffic.n_per_lane": -1}, r"traffic\.n_per_lane = -1: allowed range is \[0, "),
    ({"dt_s": 0.0}, r"dt_s = 0\.0: allowed range"),
    ({"observation.kind": "pixels"}, r"observation\.kind = 'pixels': allowed values are paper, kinematic"),
    ({"episode.on_collision": "bounce"}, r"episode\.on_collision = 'bounce'"),
    ({"ego.start_lane": 3}, r"ego\.start_lane = 3: allowed range is \[1, 2\]"),
    ({"road.finish_m": 2000.0}, r"road\.finish_m = 2000\.0: must not exceed road\.length_m"),
    ({"traffic.speed_min_mps": 30.0}, r"traffic\.speed_min_mps = 30\.0: must not exceed"),
    ({"ego.start_speed_mps": 31.0}, r"ego\.start_speed_mps = 31\.0: must not exceed ego\.v_max_mps"),
    ({"traffic.n_per_lane": "five"}, r"traffic\.n_per_lane = 'five': expected int"),
    ({"traffic.n_per_lane": True}, r"traffic\.n_per_lane = True: expected int"),
    ({"traffic.colour": "red"}, r"unknown key traffic\.colour: allowed keys are"),
    ({"weather": "rain"}, r"unknown key 'weather' in scenario"),
    ({"traffic.spawn_start_m": 1.0}, r"traffic\.spawn_start_m = 1\.0: must be at least"),
])
def test_bad_values_name_field_value_and_allowed(overrides, message):
    with pytest.raises(ValueError, match=message):
        scenarios.load("paper-n5", **overrides)


def test_unknown_key_in_file_is_named(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text('[traffic]\nn_per_lane = 3\nlanes_per_direction = 2\n')
    with pytest.raises(ValueError, match=r"unknown key traffic\.lanes_per_direction"):
        scenarios.load(path)


def test_file_scenario_and_invalid_toml(tmp_path):
    path = tmp_path / "tiny.toml"
    path.write_text('dt_s = 0.5\n[traffic]\nn_per_lane = 2\n')
    sc = scenarios.load(path)
    assert (sc.name, sc.dt_s, sc.traffic.n_per_lane) == ("tiny", 0.5, 2)
    path.write_text("dt_s = = 1")
    with pytest.raises(ValueError, match="not valid TOML"):
        scenarios.load(path)
    with pytest.raises(ValueError, match="not a built-in scenario"):
        scenarios.load("no-such-scenario")


def test_overrides_nested_and_dotted_agree():
    a = scenarios.load("paper-n5", traffic={"n_per_lane": 7}, dt_s=0.5)
    b = scenarios.load("paper-n5", **{"traffic.n_per_lane": 7, "dt_s": 0.5})
    assert a == b and a.traffic.n_per_lane == 7 and a.traffic.speed_max_mps == 25.0


def test_round_trip_through_plain_data():
    sc = scenarios.load("paper-n10")
    assert Scenario.from_dict(sc.to_dict()) == sc


def test_cross_field_nonsense_is_refused_and_numpy_scalars_are_their_values():
    import numpy as np

    with pytest.raises(ValueError, match=r"ego\.spacing_m = 3\.0: must be at least ego\.length_m = 5\.0"):
        scenarios.load("multi-ego-3", **{"ego.spacing_m": 3.0})
    with pytest.raises(ValueError, match=r"ego\.start_x_m = 1200\.0: must be below road\.finish_m = 1000\.0"):
        scenarios.load("paper-n5", **{"ego.start_x_m": 1200.0, "traffic.spawn_start_m": 1300.0,
                                      "traffic.placement": "platoon"})
    with pytest.raises(ValueError, match=r"traffic\.spawn_start_m = 1600\.0: must be below road\.length_m = 1500"):
        scenarios.load("paper-n5", **{"traffic.spawn_start_m": 1600.0, "traffic.placement": "platoon",
                                      "road.finish_m": 1000.0})
    # One speed: no braking-distance terms; 40 m + 30 x 80 m extra + 29 x (5 m + 2 m) safe gaps = 2643 m.
    with pytest.raises(ValueError, match=r"traffic\.n_per_lane = 30: a platoon .* may reach 2643 m, past "
                                         r"road\.length_m = 1500\.0"):
        scenarios.load("paper-n5", **{"traffic.n_per_lane": 30, "traffic.placement": "platoon",
                                      "traffic.speed_min_mps": 20.0, "traffic.speed_max_mps": 20.0})
    assert scenarios.load("paper-n5", **{"traffic.n_per_lane": 30, "traffic.placement": "platoon",
                                         "road.length_m": 4200.0}).traffic.n_per_lane == 30
    sc = scenarios.load("paper-n5", **{"traffic.n_per_lane": np.int64(4), "comms.dead_reckoning": np.bool_(True)})
    assert type(sc.traffic.n_per_lane) is int and sc.traffic.n_per_lane == 4 and sc.comms.dead_reckoning is True


def test_set_takes_the_top_level_time_step_and_refuses_a_field_given_twice():
    assert scenarios.parse_sets(["dt_s=0.5"]) == {"dt_s": 0.5}
    with pytest.raises(ValueError, match="--set traffic.n_per_lane: given twice"):
        scenarios.parse_sets(["traffic.n_per_lane=4", "traffic.n_per_lane=6"])


def test_a_scenario_file_that_is_not_one_is_named(tmp_path):
    deep, binary = tmp_path / "deep.toml", tmp_path / "binary.toml"
    deep.write_text("x = " + "[" * 5000 + "]" * 5000 + "\n")
    binary.write_bytes(b'name = "\xff\xfe"\n')
    for path, message in ((deep, "nested too deeply|not valid TOML"), (binary, "is not UTF-8 text")):
        with pytest.raises(ValueError, match=f"{path.name}.*({message})"):
            scenarios.load(path)


def test_a_scenario_whose_tables_would_not_fit_in_memory_is_refused_before_allocating(monkeypatch):
    import importlib

    import marl_highway

    env_module = importlib.import_module("marl_highway.env")  # (marl_highway.env is also the AEC factory)
    monkeypatch.setattr(env_module, "memory_limit_bytes", lambda: 12 * 2**30)  # as on a 24 GiB machine
    with pytest.raises(ValueError, match=r"neighbour tables of 20001 vehicles .* would take about 17\.9 GiB"):
        marl_highway.parallel_env("paper-n5", **{"traffic.n_per_lane": 10000, "traffic.placement": "platoon",
                                                 "road.length_m": 1e7})
    marl_highway.parallel_env("paper-n5", **{"traffic.n_per_lane": 10000, "traffic.placement": "platoon",
                                             "road.length_m": 1e7, "comms.model": "ground_truth"})  # no tables


def test_a_scenario_file_can_be_a_variant_of_a_base_scenario(tmp_path):
    variant = tmp_path / "mine.toml"
    variant.write_text('base = "paper-n5"\ndescription = "paper-n5, 40 % loss"\n[comms]\nmodel = "bernoulli"\n'
                       '[comms.channel]\nloss = 0.4\n')
    got = scenarios.load(variant)
    want = scenarios.load("paper-n5", **{"comms.model": "bernoulli", "comms.channel.loss": 0.4})
    assert got.to_dict() == {**want.to_dict(), "name": "mine", "description": "paper-n5, 40 % loss"}
    # A variant of a variant, and the built-in variants are their base plus their own file.
    (tmp_path / "deeper.toml").write_text(f'base = "{variant}"\n[traffic]\nn_per_lane = 7\n')
    deeper = scenarios.load(tmp_path / "deeper.toml")
    assert deeper.comms.channel == {"loss": 0.4} and deeper.traffic.n_per_lane == 7 and deeper.ego == want.ego
    assert scenarios.load("paper-n5-lossy").traffic == scenarios.load("paper-n5").traffic
    loop = tmp_path / "loop.toml"
    loop.write_text(f'base = "{loop}"\n')
    with pytest.raises(ValueError, match="leads back to itself"):
        scenarios.load(loop)
    (tmp_path / "bad.toml").write_text("base = 3\n")
    with pytest.raises(ValueError, match="base = 3: expected the name of a built-in scenario"):
        scenarios.load(tmp_path / "bad.toml")
