"""Short simulations behind the study's channel figures: delivery by distance per radio
model, the age of information per loss level, and delivery and channel load by density."""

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


DENSITIES_VEH_PER_KM = (25, 50, 100, 200, 400)
SPAN_M = (40.0, 3000.0)  # where the density road's traffic is spread
SENSE_RANGE_M = 300.0  # carrier sense: about where WINNER+ B1 reception falls to a half
RANGE_M = 500.0  # links cut off where WINNER+ B1 (23 dBm) receives under 0.2 %


def density_road(density_veh_per_km: float, steps: int, **comms_fields) -> dict:
    """Overrides of a four-lane road with ``density_veh_per_km`` vehicles spread over
    ``SPAN_M``, all at 20 m/s (equal speeds: safe gaps let any density fit), beaconing at
    10 Hz with a 0.1 s step, on WINNER+ B1 (cut off at ``RANGE_M``) with the channel's load
    measured."""
    lanes = 4
    n_per_lane = max(1, round(density_veh_per_km * (SPAN_M[1] - SPAN_M[0]) / 1000.0 / lanes))
    return {"dt_s": 0.1, "road": {"lanes": lanes, "length_m": 4000.0, "finish_m": SPAN_M[1]},
            "traffic": {"n_per_lane": n_per_lane, "speed_min_mps": 20.0, "speed_max_mps": 20.0,
                        "spawn_start_m": SPAN_M[0], "placement": "spread", "gap_extra_max_m": 0.0},
            "ego": {"start_lane": 1}, "episode": {"max_steps": steps},
            "comms": {"model": "winner_b1", "range_m": RANGE_M, "beacon_hz": 10.0, "channel_load": True,
                      "sense_range_m": SENSE_RANGE_M, **comms_fields}}


def measure_density(steps: int = 60, densities=DENSITIES_VEH_PER_KM) -> dict:
    """Per density: delivery by distance with hidden terminals (``comms.interference``)
    and its analytic curve's inputs, and the mean CBR without and with reactive DCC."""
    out = {}
    for density in densities:
        row = {}
        for key, extra in {"interference": {"interference": True, "metrics": True}, "cbr": {},
                           "cbr_dcc": {"dcc": "reactive"}}.items():
            env = parallel_env("paper-n5", **density_road(density, steps, **extra))
            run_episode(env, {}, seed=0)
            net = env.network
            if key == "interference":
                centres, attempts, ratio = net.metrics.delivery_by_distance()
                n = env.world.n
                row.update(channel=net.channel, load=net.load, dt_s=env.scenario.dt_s, centres=centres,
                           attempts=attempts, ratio=ratio, senders_per_m=n / (SPAN_M[1] - SPAN_M[0]))
            else:
                row[key] = env.comm_stats()["cbr_mean"]
        out[density] = row
    return out
