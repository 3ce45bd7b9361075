import csv
import json

import numpy as np
import pytest

import scenarios
from marl_highway.cli import main
from marl_highway.experiments.claims import convergence_episode
from marl_highway.experiments.replicate import apply_variants, configurations, replicate, run_all
from marl_highway.experiments.train import RunSpec, kinematic_minimum_s, run


def test_kinematic_minimum_closed_form():
    # from standstill: 0 -> 30 m/s at 1 m/s^2 covers 450 m in 30 s, then 550 m at 30 m/s take 19 whole steps
    assert kinematic_minimum_s(scenarios.load("paper-n5")) == 49.0
    # at speed: 20 -> 30 m/s covers 250 m in 10 s, then 750 m at 30 m/s take 25 s
    assert kinematic_minimum_s(scenarios.load("paper-n5", **{"ego.start_speed_mps": 20.0})) == 35.0


def test_same_seed_gives_bit_identical_runs():
    spec = RunSpec("x", "dyna_q", episodes=15, seed=4, trace_episodes=(14,))
    assert run(spec) == run(spec)
    assert run(spec)["episodes"] != run(RunSpec("x", "dyna_q", episodes=15, seed=5))["episodes"]


def test_parallel_and_serial_runs_agree():
    specs = configurations(8)[:2]
    assert run_all(specs, [0, 1], workers=1, progress=False) == run_all(specs, [0, 1], workers=2, progress=False)


def test_convergence_episode():
    coll = np.array([[1] * 5 + [0] * 10 + [1] * 5, [1] * 20])
    assert convergence_episode(coll).tolist() == [6.0, 21.0]


def test_no_episode_is_both_a_collision_and_a_finish():
    """A crash in the step that crosses the finish line counts as a collision only."""
    rows = [r for s in range(6) for r in run(RunSpec("x", "sarsa", "paper-n10", seed=s, episodes=60))["episodes"]]
    assert sum(r.collision for r in rows) > 0 and sum(r.reached for r in rows) > 0
    assert not any(r.collision and r.reached for r in rows)


def test_greedy_evaluation_episodes_leave_training_unchanged():
    """Evaluation drives greedily on an env of its own: the training rows are those of a run without it."""
    plain = run(RunSpec("x", "qlearning", seed=3, episodes=30))["episodes"]
    both = run(RunSpec("x", "qlearning", seed=3, episodes=30, eval_every=10))["episodes"]
    train = [r for r in both if r.phase == "train"]
    evals = [r for r in both if r.phase == "eval"]
    assert train == plain and [r.episode for r in evals] == [10, 20, 30]
    assert all(r.epsilon == 0.0 for r in evals)


def test_variants_are_validated_before_any_work():
    specs = configurations(5)
    out = apply_variants(specs, {"on_collision": "continue", "epsilon_per": "episode", "traffic": "redraw",
                                 "q_init": -100})
    assert all(s.overrides == {"episode.on_collision": "continue"} for s in out)
    assert all(s.options.epsilon.per == "episode" and s.traffic == "redraw" and s.options.q_init == -100.0
               for s in out)
    dyna = [s for s in apply_variants(specs, {"planning_steps": 2}) if s.algorithm == "dyna_q"]
    assert dyna and all(s.options.planning_steps == 2 for s in dyna)  # the learners without it leave it
    with pytest.raises(ValueError, match="variant q_init = 'low': expected a number"):
        apply_variants(specs, {"q_init": "low"})
    with pytest.raises(ValueError, match="episode.on_collision = 'bounce'"):
        apply_variants(specs, {"on_collision": "bounce"})
    with pytest.raises(ValueError, match="variant traffic = 'random'"):
        apply_variants(specs, {"traffic": "random"})
    with pytest.raises(ValueError, match="tabular learners need the discrete 'paper' observation"):
        apply_variants(specs, {"observation.kind": "kinematic"})


def test_replicate_writes_every_artefact(tmp_path):
    out = tmp_path / "paper"
    assert main(["replicate", "--seeds", "2", "--episodes", "12", "--out", str(out), "--quiet"]) == 0
    names = {p.name for p in out.iterdir()}
    assert {"episodes.csv", "traces.csv", "run.json", "report.md", "fig2_collisions.png", "fig3_distance_time.png",
            "fig4_collisions_n.png", "fig5_acceleration.png", "fig6_epsilon.png"} <= names
    rows = list(csv.DictReader((out / "episodes.csv").open()))
    assert len(rows) == 6 * 2 * (12 + 1)  # 12 training episodes and one greedy evaluation each
    assert {"label", "algorithm", "n", "epsilon_schedule", "seed", "episode", "collision", "distance_m",
            "travel_time_s", "steps", "return", "epsilon", "mean_speed_mps"} <= set(rows[0])
    meta = json.loads((out / "run.json").read_text())
    assert meta["seeds"] == [0, 1] and meta["package_version"] and meta["runs"][0]["scenario"]["name"] == "paper-n5"
    report = (out / "report.md").read_text()
    assert "marl-highway replicate --seeds 2" in report and meta["package_version"] in report
    assert report.count("**holds**") + report.count("**does not hold**") + report.count("**inconclusive") == 8
    # Replays: the last training episode of seed 0 in each configuration, the run's own episode.
    from marl_highway.traces import load

    assert report.count("](replays/") == 6 and set(meta["replays"]) == {r["label"] for r in meta["runs"]}
    for label, page in meta["replays"].items():
        assert (out / page).is_file()
        trace = load(out / "replays" / label)
        row = next(r for r in rows if r["label"] == label and r["seed"] == "0" and r["episode"] == "12"
                   and r["phase"] == "train")
        assert len(trace.t_s) - 1 == int(row["steps"])
        assert np.nansum(trace.reward[:, 0]) == pytest.approx(float(row["return"]))
    first = (out / "episodes.csv").read_bytes()
    replicate(out, seeds=2, episodes=12, workers=1, progress=False)
    assert (out / "episodes.csv").read_bytes() == first  # same seeds, same numbers
    assert not list(out.glob(".*.tmp"))  # atomic writes leave no temporaries


def test_bad_replicate_input(capsys):
    assert main(["replicate", "--variant", "speed_units=furlongs", "--episodes", "2", "--seeds", "1"]) == 2
    assert "reward.speed_units = 'furlongs'" in capsys.readouterr().err


@pytest.mark.parametrize("algorithm", ["qlearning", "sarsa", "dyna_q"])
def test_learning_is_real(algorithm):
    """Over 12 seeds at n = 5 on the default reading: collisions fall (paired over seeds), most
    seeds converge, and the finishing episodes come near the kinematic minimum. The paper's
    comparative claims are not asserted."""
    from marl_highway.stats import compare_paired

    episodes = [run(RunSpec("t", algorithm, seed=s))["episodes"] for s in range(12)]
    coll = np.array([[r.collision for r in ep] for ep in episodes])
    reached = np.array([[r.reached for r in ep] for ep in episodes])
    time_s = np.array([[r.travel_time_s for r in ep] for ep in episodes])
    c = compare_paired(coll[:, 150:].mean(axis=1), coll[:, :50].mean(axis=1))
    assert c.difference < 0 and c.p < 0.05
    assert np.mean(convergence_episode(coll) <= 200) > 0.5
    late = time_s[:, 150:][reached[:, 150:] == 1]
    assert late.size and late.mean() <= 1.20 * kinematic_minimum_s(scenarios.load("paper-n5"))
