"""Record one episode and replay it: a GIF, an interactive page and SUMO floating car data.

    python examples/replay_episode.py

The ego keeps to lane 2 and accelerates (Table I a_4) through paper-n10's traffic over a
lossy channel, its lost messages kept too. Writes under results/examples/replay/: the trace
(episode.npz, episode.json), episode.gif, episode.html (open it in a browser) and fcd.xml.
"""

from pathlib import Path

import marl_highway
from marl_highway.runner import run_episode
from marl_highway.traces import recorded, write_fcd, write_html, write_video

OUT = Path("results/examples/replay")

lossy = {"model": "bernoulli", "channel": {"loss": 0.3}}
env = recorded(marl_highway.parallel_env("paper-n10", comms=lossy), dropped=True)
summary = run_episode(env, {"ego_0": lambda obs: 3}, seed=0)
trace = env.trace
trace.save(OUT / "episode")
write_video(trace, OUT / "episode.gif", fps=8)
write_html(trace, OUT / "episode.html")
write_fcd(trace, OUT / "fcd.xml")
sent, delivered, dropped = trace.counts.sum(axis=0)
print(f"{summary.steps} steps, ego_0 at {env.unwrapped.world.x_m[0]:.0f} m, collisions {summary.collisions['ego_0']}; "
      f"{sent} messages sent, {dropped} lost; written to {OUT}/")
