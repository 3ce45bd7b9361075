"""Short simulations behind the study's channel figures: delivery by distance per radio
model, and the age of information per loss level."""

from __future__ import annotations

from .. import parallel_env
from ..runner import run_episode


def measure_channels(steps: int = 60) -> dict:
    """Simulated delivery by distance of each radio model on scale-100 (no range cut-off)."""
    out = {}
    models = {"winner_b1": {}, "log_distance": {}, "nakagami": {}, "bernoulli 0.3": {"channel": {"loss": 0.3}}}
    for name, kw in models.items():
        model = name.split()[0]
        env = parallel_env("scale-100", comms={"model": model, "range_m": float("inf"), "metrics": True,
                                              "beacon_hz": float("inf"), **kw}, episode={"max_steps": steps})
        run_episode(env, {}, seed=0)
        centres, attempts, ratio = env.network.metrics.delivery_by_distance()
        out[name] = (env.network.channel, centres, attempts, ratio)
    return out


def measure_aoi(steps: int = 300) -> dict:
    out = {}
    for loss in (0.0, 0.3, 0.6, 0.9):
        env = parallel_env("paper-n5", comms={"model": "bernoulli", "channel": {"loss": loss}, "metrics": True,
                                              "max_age_s": 60.0},
                           road={"finish_m": 1e6, "length_m": 1e6}, episode={"max_steps": steps})
        run_episode(env, {}, seed=0)
        out[f"loss {loss:g}"] = env.network.metrics.age_hist
    return out
