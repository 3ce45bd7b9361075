"""Three egos learn at once among scripted traffic, each with its own algorithm.

    python examples/three_learning_egos.py      # then open results/examples/three-egos/learning_curves.png

The same from the command line:
    marl-highway train --scenario multi-ego-3 --learner ego_0=sarsa --learner ego_1=qlearning \\
        --learner ego_2=dyna_q --episodes 60 --out results/examples/three-egos --force

Each run starts afresh (overwrite=True, --force); resume=True (--resume) continues one instead.
"""

from marl_highway.experiments.multi import train

OUT = "results/examples/three-egos"
trainer = train("multi-ego-3", {"ego_0": "sarsa", "ego_1": "qlearning", "ego_2": "dyna_q"}, episodes=60, seed=0,
                out=OUT, overwrite=True)
for agent in ("ego_0", "ego_1", "ego_2"):
    rows = [r for r in trainer.rows if r.agent == agent]  # one AgentEpisode per episode
    early, late = rows[:20], rows[-20:]
    partners = {p for r in rows for p in r.collided_with.split(";") if p}
    hits = [sum(r.collision for r in part) for part in (early, late)]
    print(f"{agent} ({rows[0].algorithm}): collisions in episodes 1-20: {hits[0]}, 41-60: {hits[1]}; "
          f"collided with {', '.join(sorted(partners)) or 'nobody'}")
print(f"rows, plots and checkpoints in {OUT}/ (continue with train(..., out={OUT!r}, resume=True))")
