"""The readings of the paper: declared once, bound to the shipped defaults, the rule, and the map."""

import csv
import json

import numpy as np
import pytest

import scenarios
from marl_highway.cli import main
from marl_highway.experiments import readings as R
from marl_highway.experiments.replicate import apply_variants, configurations
from marl_highway.experiments.train import RunSpec


def test_every_choice_has_its_sentence_and_one_default():
    choices = R.load()
    names = {c.name for c in choices}
    assert {"ego_start", "placement", "traffic_speeds", "dt", "accel_step", "epsilon_t", "reward_units",
            "on_collision", "traffic_scenario", "relative_speed", "q_init"} <= names
    for c in choices:
        assert c.paper and len(c.alternatives) >= 2 and sum(a.default for a in c.alternatives) == 1


def test_the_shipped_defaults_are_the_default_reading():
    """Running the default reading changes nothing: the scenario files and the run options agree with it."""
    choices = R.load()
    var = R.variants(R.default_reading(choices), choices)
    specs = configurations(20)
    assert apply_variants(specs, {k: v for k, v in var.items() if k in ("epsilon_per", "traffic", "q_init")}) == specs
    for name in ("paper-n5", "paper-n10"):
        plain = scenarios.load(name)
        fields = {k: v for k, v in var.items() if k not in ("epsilon_per", "traffic", "q_init")}
        assert scenarios.load(name, **fields) == plain
    assert RunSpec("x").options.q_init == var["q_init"] and RunSpec("x").traffic == var["traffic"]
    assert RunSpec("x").options.epsilon.per == var["epsilon_per"]


def test_literal_order_starts_at_the_text_and_never_moves_away_faster():
    choices = R.load()
    order = R.literal_order(choices)
    assert len(order) == np.prod([len(c.alternatives) for c in choices])
    deps = [R.departure(r, choices) for r in order]
    assert deps[0] == 0 and deps == sorted(deps)
    assert R.reading_name(order[0], choices) == "default"  # the shipped default is the most literal reading
    # of equal departure, the reading that keeps the firmer (earlier) choices literal comes first
    ones = [r for r in order if R.departure(r, choices) == 1]
    changed = [next(k for k, c in enumerate(choices) if r[c.name] != c.default.name) for r in ones]
    assert changed == sorted(changed, reverse=True)


def test_fig2_behaviour():
    falling = np.zeros((12, 200))
    falling[:, :30] = 1  # every seed collides at first, then never
    assert R.fig2_behaviour(falling)["passes"]
    flat = np.tile(np.arange(200) % 3 == 0, (12, 1)).astype(float)
    assert not R.fig2_behaviour(flat)["collisions_fall"]
    never = np.ones((12, 200))
    never[:, :5] = 1
    assert not R.fig2_behaviour(never)["passes"]


def test_bad_readings_are_refused_with_the_field():
    text = '[[choice]]\nname = "x"\n[[choice.alternative]]\nname = "a"\ndeparture = 0\ndefault = true\n' \
           'set = { "ego.start_speed_mps" = -1.0 }\n[[choice.alternative]]\nname = "b"\ndeparture = 1\nset = {}\n'
    with pytest.raises(ValueError, match=r"ego.start_speed_mps = -1.0: allowed range"):
        R.load(text)
    with pytest.raises(ValueError, match="exactly one alternative default"):
        R.load(text.replace("default = true\n", ""))
    with pytest.raises(ValueError, match="reading placement = 'diagonal': allowed values are spread, platoon"):
        R.parse_reading("placement=diagonal", R.load())


@pytest.mark.slow
def test_readings_quick_writes_the_map_and_resumes(tmp_path, capsys):
    out = tmp_path / "readings"
    assert main(["readings", "--quick", "--out", str(out), "--quiet"]) == 0
    for name in ("readings.md", "readings.csv", "readings.png", "readings.json", "readings.sqlite"):
        assert (out / name).is_file()
    rows = list(csv.DictReader((out / "readings.csv").open()))
    choices = R.load()
    n_oat = 1 + sum(len(c.alternatives) - 1 for c in choices)
    assert n_oat < len(rows) <= n_oat + 4 and rows[0]["reading"] == "default"
    meta = json.loads((out / "readings.json").read_text())
    assert meta["tried"][0]["reading"] == "default" and meta["seeds"] == 3 and meta["package_version"]
    md = (out / "readings.md").read_text()
    assert "## The rule" in md and "## How robust each claim is" in md and "power:" in md
    first = (out / "readings.csv").read_bytes()
    capsys.readouterr()
    assert main(["readings", "--quick", "--out", str(out), "--quiet"]) == 0  # every cell is in the store
    assert (out / "readings.csv").read_bytes() == first


def test_sensitivity_is_an_alias_of_readings():
    from marl_highway.cli import build_parser

    args = build_parser().parse_args(["sensitivity", "--quick"])
    assert args.func.__name__ == "_cmd_readings" and args.quick


@pytest.mark.parametrize("command", ["readings", "replicate"])
def test_nothing_to_run_is_refused_before_any_work(command, tmp_path, capsys):
    assert main([command, "--seeds", "0", "--episodes", "4", "--out", str(tmp_path / "x"), "--quiet"]) == 2
    assert "--seeds 0, --episodes 4: both must be at least 1" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
