"""The docs site builds with warnings as errors, and its env cards say what the envs are."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

import marl_highway
import scenarios
from marl_highway.cards import env_card

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("name", scenarios.names())
def test_an_env_card_states_what_its_env_is(name):
    card, env = env_card(name), marl_highway.parallel_env(name)
    sc = env.scenario
    assert card.startswith(f"# {name}\n\n{sc.description}\n")
    assert f"| Agents | {len(env.possible_agents)}: " in card
    assert f"`{env.action_space('ego_0')}`: 0 {env.action_meanings[0]}" in card
    assert f"`{sc.observation.kind}`: `{env.observation_space('ego_0')}`" in card
    assert f"{sc.reward.collision_reward:g} on a collision, else -{sc.reward.speed_weight:g} (v - v_max)^2" in card
    assert f"after {sc.episode.max_steps} steps" in card and f"a collision: `{sc.episode.on_collision}`" in card
    comms_row = next(line for line in card.splitlines() if line.startswith("| Communication |"))
    assert ("none" in comms_row) == (sc.comms.model == "ground_truth") and (
        sc.comms.model == "ground_truth" or f"`{sc.comms.model}` channel" in comms_row)
    assert (ROOT / "scenarios" / "data" / f"{name}.toml").read_text().strip() in card


@pytest.mark.slow
def test_the_docs_build_with_warnings_as_errors(tmp_path):
    site = tmp_path / "site"
    done = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-d", str(site)], cwd=ROOT,
                          capture_output=True, text=True, timeout=300,
                          env={**os.environ, "NO_MKDOCS_2_WARNING": "1"})
    assert done.returncode == 0, done.stderr[-3000:]
    for name in scenarios.names():
        assert f"marl_highway/{name}-v0" in (site / "envs" / name / "index.html").read_text()
    assert "marl_highway_v0" in (site / "envs" / "index.html").read_text()  # the env module's card
    api = (site / "api" / "envs" / "index.html").read_text()
    assert "HighwayEnv" in api and "action_mask" in api  # the API pages come from the docstrings


def test_the_cli_prints_a_card_and_refuses_an_unknown_name(capsys):
    from marl_highway.cli import main

    assert main(["scenarios", "--card", "paper-n10"]) == 0
    assert capsys.readouterr().out == env_card("paper-n10")
    assert main(["scenarios", "--card", "paper-n11"]) == 2
    assert "--card 'paper-n11': allowed values are" in capsys.readouterr().err


def test_the_readme_gif_is_a_small_replay_the_example_makes():
    from PIL import Image

    gif = ROOT / "docs" / "replay.gif"
    assert "![An episode replayed](docs/replay.gif)" in (ROOT / "README.md").read_text()
    assert gif.stat().st_size <= 1_000_000
    env = marl_highway.parallel_env("paper-n10", comms={"model": "bernoulli", "channel": {"loss": 0.3}})
    from marl_highway.runner import run_episode

    steps = run_episode(env, {"ego_0": lambda obs: 3}, seed=0).steps  # examples/replay_episode.py's episode
    with Image.open(gif) as im:
        assert im.n_frames == steps + 1 and im.size == (960, 144)


def test_the_env_modules_docstring_is_the_default_scenarios_card():
    import importlib

    from marl_highway import cards, highway_v0

    env_module = importlib.import_module("marl_highway.env")
    assert env_module.__doc__ == cards.module_doc() and cards.module_doc() in highway_v0.__doc__
    env = marl_highway.parallel_env("paper-n5")
    rows = dict(line.strip("| ").split(" | ", 1) for line in env_module.__doc__.splitlines()
                if line.startswith("| ") and " | " in line.strip("| "))
    assert rows["Agents"].startswith(f"{len(env.possible_agents)}: ")
    assert rows["Observations"] == f"`paper`: `{env.observation_space('ego_0')}`"
    assert rows["Actions"].startswith(f"`{env.action_space('ego_0')}`: 0 {env.action_meanings[0]}")
    # A scenario's card follows its file: another scenario, other values.
    assert "veh_19" in cards.module_doc("paper-n10") and "veh_19" not in env_module.__doc__
