import csv
import json

import numpy as np
import pytest

import scenarios
from marl_highway.cli import main
from marl_highway.experiments.claims import convergence_episode, paired_test, two_sample_test
from marl_highway.experiments.replicate import apply_variants, configurations, replicate, run_all
from marl_highway.experiments.train import RunSpec, kinematic_minimum_s, run


def test_kinematic_minimum_closed_form():
    # 20 -> 30 m/s at 1 m/s^2 covers 250 m in 10 s, then 750 m at 30 m/s takes 25 s
    assert kinematic_minimum_s(scenarios.load("paper-n5")) == 35.0


def test_same_seed_gives_bit_identical_runs():
    spec = RunSpec("x", "dyna_q", episodes=15, seed=4, trace_episodes=(14,))
    assert run(spec) == run(spec)
    assert run(spec)["episodes"] != run(RunSpec("x", "dyna_q", episodes=15, seed=5))["episodes"]


def test_parallel_and_serial_runs_agree():
    specs = configurations(8)[:2]
    assert run_all(specs, [0, 1], workers=1, progress=False) == run_all(specs, [0, 1], workers=2, progress=False)


def test_statistics():
    coll = np.array([[1] * 5 + [0] * 10 + [1] * 5, [1] * 20])
    assert convergence_episode(coll).tolist() == [6.0, 21.0]
    diff, p, n = paired_test(np.arange(10.0) + 5, np.arange(10.0))
    assert (diff, n) == (5.0, 10) and p == pytest.approx(2 / 1024)  # only the all-same-sign patterns
    assert paired_test(np.ones(6), np.ones(6))[1] == 1.0
    diff, p, _ = two_sample_test(np.full(10, 3.0), np.full(10, 1.0))
    assert diff == 2.0 and p < 0.001


def test_variants_are_validated_before_any_work():
    specs = configurations(5)
    out = apply_variants(specs, {"on_collision": "continue", "epsilon_per": "step", "traffic": "redraw"})
    assert all(s.overrides == {"episode.on_collision": "continue"} for s in out)
    assert all(s.epsilon.per == "step" and s.traffic == "redraw" for s in out)
    with pytest.raises(ValueError, match="episode.on_collision = 'bounce'"):
        apply_variants(specs, {"on_collision": "bounce"})
    with pytest.raises(ValueError, match="variant traffic = 'random'"):
        apply_variants(specs, {"traffic": "random"})


def test_replicate_writes_every_artefact(tmp_path):
    out = tmp_path / "paper"
    assert main(["replicate", "--seeds", "2", "--episodes", "12", "--out", str(out), "--quiet"]) == 0
    names = {p.name for p in out.iterdir()}
    assert {"episodes.csv", "traces.csv", "run.json", "report.md", "fig2_collisions.png", "fig3_distance_time.png",
            "fig4_collisions_n.png", "fig5_acceleration.png", "fig6_epsilon.png"} <= names
    rows = list(csv.DictReader((out / "episodes.csv").open()))
    assert len(rows) == 6 * 2 * 12
    assert {"label", "algorithm", "n", "epsilon_schedule", "seed", "episode", "collision", "distance_m",
            "travel_time_s", "steps", "return", "epsilon", "mean_speed_mps"} <= set(rows[0])
    meta = json.loads((out / "run.json").read_text())
    assert meta["seeds"] == [0, 1] and meta["package_version"] and meta["runs"][0]["scenario"]["name"] == "paper-n5"
    report = (out / "report.md").read_text()
    assert "marl-highway replicate --seeds 2" in report and meta["package_version"] in report
    assert report.count("**holds**") + report.count("**does not hold**") + report.count("**inconclusive") == 8
    first = (out / "episodes.csv").read_bytes()
    replicate(out, seeds=2, episodes=12, workers=1, progress=False)
    assert (out / "episodes.csv").read_bytes() == first  # same seeds, same numbers
    assert not list(out.glob(".*.tmp"))  # atomic writes leave no temporaries


def test_bad_replicate_input(capsys):
    assert main(["replicate", "--variant", "speed_units=furlongs", "--episodes", "2", "--seeds", "1"]) == 2
    assert "reward.speed_units = 'furlongs'" in capsys.readouterr().err


@pytest.mark.parametrize("algorithm", ["qlearning", "sarsa", "dyna_q"])
def test_learning_is_real(algorithm):
    """Over 10 seeds at n = 5: fewer collisions at the end than at the start, and the
    finishing episodes near the kinematic minimum. The paper's contested claims are not asserted."""
    episodes = [run(RunSpec("t", algorithm, seed=s))["episodes"] for s in range(10)]
    coll = np.array([[r[7] for r in ep] for ep in episodes])
    reached = np.array([[r[8] for r in ep] for ep in episodes])
    time_s = np.array([[r[11] for r in ep] for ep in episodes])
    assert coll[:, 150:].mean() < coll[:, :50].mean()
    late = time_s[:, 150:][reached[:, 150:] == 1]
    assert late.size and late.mean() <= 1.10 * kinematic_minimum_s(scenarios.load("paper-n5"))
