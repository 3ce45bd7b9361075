"""What one agent knows of the road through a lossy, delayed V2V channel, against the truth.

    python examples/what_the_ego_hears.py
"""

import marl_highway
from comms import components
from marl_highway.runner import ScriptedDriver

for comms in ({"model": "ideal"}, {"model": "bernoulli", "channel": {"loss": 0.5}, "latency_s": 1.0},
              {"model": "winner_b1", "channel": {"tx_power_dbm": 10.0}, "sensor_range_m": 30.0}):
    env = marl_highway.parallel_env("paper-n10", comms={**comms, "metrics": True})
    obs, _ = env.reset(seed=1)
    driver = ScriptedDriver(env, learners=set())  # every vehicle scripted
    driver.reset()
    for _ in range(10):
        obs, *_ = env.step(driver.actions())
    heard = env.neighbour_table("ego_0")
    stats = env.comm_stats()
    print(f"{comms}:")
    print(f"  ego_0 observes {obs['ego_0'].tolist()} (D1..D4, V1..V4) and holds {len(heard)} table entries")
    for sender, e in sorted(heard.items(), key=lambda kv: kv[1]["x"])[:3]:
        print(f"    {sender}: heard x = {e['x']:.1f} m, age {e['age']:.1f} s")
    print(f"  delivery ratio {stats['delivery_ratio']:.2f}, mean age of information {stats['aoi_mean_s']:.2f} s, "
          f"groups of connected vehicles in the last step: {len(components(env.comm_graph()))}")
