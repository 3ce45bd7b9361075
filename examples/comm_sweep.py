"""A small resumable sweep over packet loss into SQLite, exported as CSV, summarised.

    python examples/comm_sweep.py    # run it twice: the second run finds every cell done

Writes results/examples/comm-sweep.sqlite and .csv.
"""

import csv
from collections import defaultdict
from pathlib import Path

from marl_highway.experiments.sweep import Sweep, execute, export_csv, parse_grid

grid = parse_grid(["comms.model=bernoulli", "comms.channel.loss=0,0.5,0.9"])
sweep = Sweep("paper-n5", grid, seeds=2, episodes=30, algorithms=("sarsa",))
OUT = Path("results/examples")
print(execute(sweep, OUT / "comm-sweep.sqlite", progress=False))
export_csv(OUT / "comm-sweep.sqlite", OUT / "comm-sweep.csv")

late = defaultdict(list)
for row in csv.DictReader(open(OUT / "comm-sweep.csv")):
    if int(row["episode"]) > 20:
        late[row["comms_channel_loss"]].append(int(row["collision"]))
for loss, collisions in sorted(late.items()):
    print(f"loss {loss}: collision rate in episodes 21-30 = {sum(collisions) / len(collisions):.2f}")
