import json

import numpy as np
import pytest

from marl_highway.cli import main
from marl_highway.experiments import study


@pytest.mark.slow
def test_quick_comm_degradation_study_end_to_end(tmp_path, capsys):
    out = tmp_path / "comm"
    assert main(["study", "comm-degradation", "--quick", "--out", str(out), "--quiet"]) == 0
    for name in ("report.md", "study.json", "metrics_vs_loss.png", "heatmap_loss_latency.png",
                 "pdr_vs_distance.png", "aoi_cdf.png", "learning_curves_loss.png", "pdr_by_density.png",
                 "cbr_vs_density.png", "collisions_vs_penetration.png"):
        assert (out / name).is_file(), name
    meta = json.loads((out / "study.json").read_text())
    assert meta["quick"] and meta["package_version"] and "loss" in meta["grids"]
    report = (out / "report.md").read_text()
    assert "marl-highway study comm-degradation --quick" in report
    assert "late collision rate with sensors only" in report and "decisions break down" in report
    assert "penetration (sensors 60 m), CPM on: decisions break down" in report
    assert "CPM on against off, late collision rate by density" in report and "## Channel load by density" in report
    road = meta["density_road"]
    assert road["cbr_dcc"]["400"] < road["cbr"]["400"]  # (JSON keys are text)
    # rerunning resumes: every cell is already in its database
    assert main(["study", "comm-degradation", "--quick", "--out", str(out), "--quiet"]) == 0


def test_study_measures_follow_the_channel():
    columns = ["algorithm", "seed", "episode", "collision", "reached", "min_ttc_s", "share_ttc_below_3s",
               "travel_time_s", "delivery_ratio", "aoi_mean_s", "position_error_m", "cbr_mean", "dcc_level_mean",
               "comms_channel_loss"]
    rows = [("sarsa", s, e, int(e < 3), 1, 2.0, 0.1, 40.0, 0.7, 0.5, 3.0, None, None, 0.3)
            for s in range(2) for e in range(8)]
    m = study.per_seed(columns, rows, {"comms.channel.loss": 0.3}, "sarsa", episodes=8)
    assert m["collision"].tolist() == [0.0, 0.0] and m["delivery_ratio"].tolist() == [0.7, 0.7]
    assert m["convergence"].tolist() == [9.0, 9.0]  # 10 collision-free in a row never happen in 8 episodes
    assert np.isnan(m["cbr_mean"]).all() and np.isnan(m["dcc_level_mean"]).all()  # not measured: not a zero


def test_unknown_study_and_keys():
    with pytest.raises(ValueError, match="study 'nope'"):
        study.load("nope")


def test_delivery_under_load_follows_the_load_aware_model_at_every_density():
    """Simulated delivery by distance with hidden terminals (WINNER+ B1, 10 Hz, 0.1 s steps) against
    the radio's curve times (1 - 2T/dt)^(rho min(d, 2R)): within 0.06 in every distance bin with 50
    or more attempts (the road's ends, where fewer terminals hide, put the simulation above the
    model), and below the radio's curve once the road is dense."""
    from comms.load import loaded_reception
    from marl_highway.experiments.channels import measure_density

    for density, row in measure_density(20, (50, 400)).items():
        ok = row["attempts"] >= 50
        d = row["centres"][ok]
        model = loaded_reception(row["channel"], row["load"], row["senders_per_m"], row["dt_s"], d)
        assert np.abs(row["ratio"][ok] - model).max() < 0.06, density
        if density == 400:
            near = d < 200
            assert (row["ratio"][ok][near] < row["channel"].reception_probability(d[near]) - 0.1).any()
            assert row["cbr"] > 0.59 > row["cbr_dcc"]  # past DCC's Restrictive threshold, and held below it
