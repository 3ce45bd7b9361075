"""Learner options are one dataclass per learner: fields give validation, CLI flags and records."""

import argparse
from dataclasses import dataclass

import pytest

from marl_highway.engine import training
from marl_highway.experiments.train import RunSpec, run
from marl_highway.learners import OPTION_CLASSES, DynaQ, Options, Sarsa, make, options_for
from marl_highway.learners.options import add_flags, given, option


def test_each_learner_takes_its_own_options_and_refuses_others():
    assert make("dyna_q", 6, planning_steps=3).planning_steps == 3
    assert isinstance(options_for("dyna_q"), DynaQ.Options) and options_for("sarsa") == Options()
    with pytest.raises(ValueError, match="planning_steps = 3: not an option of this learner; its options are alpha"):
        make("sarsa", 6, planning_steps=3)
    assert options_for("sarsa", {"planning_steps": 3, "alpha": 0.5}, strict=False) == Options(alpha=0.5)
    with pytest.raises(ValueError, match=r"planning_steps = 2.5: expected an integer"):
        DynaQ.Options(planning_steps=2.5)
    with pytest.raises(ValueError, match="sarsa takes Options"):
        Sarsa(6, options="fast")


def test_the_cli_flags_are_the_option_fields():
    parser = argparse.ArgumentParser()
    add_flags(parser, OPTION_CLASSES)
    flags = {a.option_strings[0] for a in parser._actions if a.option_strings and a.dest.startswith("option_")}
    assert flags == {"--alpha", "--discount", "--epsilon", "--q-init", "--planning-steps"}
    args = parser.parse_args(["--planning-steps", "2", "--epsilon", "0.3"])
    assert given(args) == {"planning_steps": 2, "epsilon": "0.3"}
    assert options_for("dyna_q", given(args)).epsilon.start == 0.3


@dataclass(frozen=True)
class WithTrace(Options):
    """A newcomer's hyper-parameter: one field."""

    trace_decay: float = option(0.0, "eligibility trace decay (unused here)", 0.0, 1.0)


def test_a_new_option_is_one_field_and_runs_through_the_env_until_the_compiled_run_knows_it(monkeypatch):
    monkeypatch.setattr(Sarsa, "Options", WithTrace)
    assert training.unsupported(RunSpec("x", "sarsa")) is None  # at its default the compiled run is the same
    spec = RunSpec("x", "sarsa", episodes=2, options={"trace_decay": 0.5})
    assert spec.options.trace_decay == 0.5
    assert training.unsupported(spec) == "learner option trace_decay"
    assert len(run(spec)["episodes"]) == 2  # engine "auto" takes the env path
    parser = argparse.ArgumentParser()
    add_flags(parser, [WithTrace])
    assert given(parser.parse_args(["--trace-decay", "0.7"])) == {"trace_decay": 0.7}
