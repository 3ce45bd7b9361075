"""The same Sarsa ego against the paper's random-speed traffic and against reactive IDM/MOBIL traffic.

    python examples/idm_traffic.py

IDM vehicles brake for a slower leader and MOBIL lets them change lanes, so the ego
meets traffic that reacts to it; the [idm] and [mobil] tables of a scenario hold the
standard parameters (see paper-n5-idm).
"""

from marl_highway.experiments.multi import train

for scenario in ("paper-n5", "paper-n5-idm"):
    rows = train(scenario, {"ego_0": "sarsa"}, episodes=80, seed=0, traffic="redraw").rows
    late = rows[-40:]
    reached = [r for r in late if r.reached]  # one AgentEpisode per episode
    mean_time = sum(r.travel_time_s for r in reached) / len(reached) if reached else float("nan")
    print(f"{scenario:>13}: episodes 41-80: {sum(r.collision for r in late)} collisions, "
          f"{len(reached)} reached the finish, mean travel time {mean_time:.1f} s")
