"""The experiment commands: replicate, readings (alias sensitivity), train, sweep, export, study."""

from __future__ import annotations

import argparse
import shlex
import time
from pathlib import Path


def int_at_least(low: int, hint: str = ""):
    """An argparse type: an integer >= ``low``, refused by name otherwise."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r}: expected an integer >= {low}") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"{value}: must be an integer >= {low}{hint}")
        return value
    return parse


seed_arg = int_at_least(0)  # what numpy's SeedSequence takes
workers_arg = int_at_least(1, " (leave it out for one per core)")


def _command(args: argparse.Namespace) -> str:
    return "marl-highway " + " ".join(shlex.quote(a) for a in args.argv)


def _variants(pairs: list[str] | None) -> dict:
    from scenarios import parse_value

    out = {}
    for pair in pairs or []:
        key, eq, raw = pair.partition("=")
        if not eq:
            raise ValueError(f"--variant {pair!r}: expected KEY=VALUE, e.g. on_collision=continue")
        out[key] = parse_value(raw)
    return out


def _cmd_replicate(args: argparse.Namespace) -> int:
    from .claims import paper_claims
    from .replicate import replicate

    results = replicate(Path(args.out), seeds=args.seeds, episodes=args.episodes, variants=_variants(args.variant),
                        workers=args.workers, progress=not args.quiet, command=_command(args), engine=args.engine)
    print(f"{len(results.episodes)} episodes in {results.meta['wall_s']} s -> {args.out}/ "
          "(episodes.csv, traces.csv, run.json, fig2..fig6, report.md)")
    for c in paper_claims(results):
        print(f"  {c['verdict']:<14} {c['claim']}")
    return 0


def _cmd_readings(args: argparse.Namespace) -> int:
    from .reading_map import run

    path = run(Path(args.out), seeds=args.seeds, episodes=args.episodes, quick=args.quick, backend=args.backend,
               workers=args.workers, progress=not args.quiet, command=_command(args))
    print(f"-> {path} (readings.csv, readings.png, readings.json, readings.sqlite)")
    return 0


def _cmd_sweep(args: argparse.Namespace) -> int:
    from .sweep import Sweep, execute, parse_grid

    algorithms = tuple(a for a in args.algorithms.split(",") if a)
    sweep = Sweep(args.scenario, parse_grid(args.set), seeds=args.seeds, episodes=args.episodes,
                  algorithms=algorithms)
    t0 = time.perf_counter()
    counts = execute(sweep, args.db, backend=args.backend, workers=args.workers, ray_address=args.ray_address,
                     append=args.append, progress=not args.quiet)
    print(f"{counts['done']} cells done, {counts['failed']} failed, {counts['skipped']} already done "
          f"in {time.perf_counter() - t0:.1f} s -> {args.db}")
    return 1 if counts["failed"] else 0


def _cmd_export(args: argparse.Namespace) -> int:
    from .sweep import export_csv

    print(f"{export_csv(args.db, args.csv)} episodes -> {args.csv}")
    return 0


def _cmd_study(args: argparse.Namespace) -> int:
    from .study import run

    path = run(args.name, Path(args.out), quick=args.quick, workers=args.workers, backend=args.backend,
               progress=not args.quiet, command=_command(args))
    print(f"-> {path}")
    return 0


def _cmd_train(args: argparse.Namespace) -> int:
    import scenarios

    from ..env import HighwayEnv
    from ..learners.options import given
    from .multi import MultiRun, Trainer, parse_learners

    overrides = scenarios.parse_sets(args.set)
    agents = HighwayEnv.agent_names(scenarios.load(args.scenario, **overrides))
    mapping = parse_learners(args.learner, args.everyone, agents)
    run = MultiRun(scenario=args.scenario, overrides=overrides, learners=mapping, share=args.share,
                   options=given(args), seed=args.seed, episodes=args.episodes, traffic=args.traffic,
                   checkpoint_every=args.checkpoint_every)
    trainer = Trainer(run, args.out, overwrite=args.force)
    if args.resume:
        trainer.resume()
    rows = trainer.train(progress=not args.quiet)
    late = max(1, min(50, args.episodes // 4))
    print(f"{len(trainer.roster.learners)} learners, {trainer.done} episodes -> {args.out}/ "
          "(agents.csv, run.json, learning_curves.png, checkpoints/)")
    for agent in trainer.roster.learners:
        mine = [r for r in rows if r.agent == agent]
        first, last = mine[:late], mine[-late:]
        print(f"  {agent:<8} {mine[0].algorithm:<14} collisions: first {late} episodes "
              f"{sum(r.collision for r in first)}, last {late} {sum(r.collision for r in last)}; mean return last "
              f"{late}: {sum(r.return_ for r in last) / len(last):.1f}")
    return 0


def register(sub) -> None:
    from ..learners import OPTION_CLASSES
    from ..learners.options import add_flags

    p = sub.add_parser("train", help="train any set of vehicles at once (multi-learner), resumable",
                       description="Train tabular learners on any vehicles of a scenario together; every other "
                                   "vehicle follows the scenario's traffic policy. Writes agents.csv (one row per "
                                   "learner per episode, with whom it collided), run.json, learning_curves.png "
                                   "and checkpoints/ (NPZ tables + manifest; --resume continues from them).")
    p.add_argument("--scenario", default="multi-ego-3", help="built-in name or TOML path (default multi-ego-3)")
    p.add_argument("--learner", action="append", metavar="AGENT=ALGORITHM",
                   help="a learning vehicle, e.g. --learner ego_0=sarsa --learner veh_3=qlearning (repeatable; "
                        "default: every ego learns sarsa)")
    p.add_argument("--everyone", metavar="ALGORITHM", default=None,
                   help="every vehicle learns with ALGORITHM (independent learners; --learner entries override)")
    p.add_argument("--share", action="store_true",
                   help="parameter sharing: agents with the same algorithm share one table")
    p.add_argument("--episodes", type=int, default=200, help="episodes (default 200)")
    p.add_argument("--seed", type=seed_arg, default=0, help="seed (default 0)")
    p.add_argument("--traffic", default="fixed", choices=["fixed", "redraw"],
                   help="the seed's one scenario every episode (fixed), or a new one per episode (redraw)")
    add_flags(p, OPTION_CLASSES)  # one flag per learner option: --alpha, --planning-steps, ...
    p.add_argument("--set", action="append", metavar="SECTION.FIELD=VALUE",
                   help="override a scenario field, e.g. --set traffic.policy=idm_mobil (repeatable)")
    p.add_argument("--out", default="results/train", help="output folder (default results/train)")
    p.add_argument("--checkpoint-every", type=int, default=50, help="episodes between checkpoints (default 50)")
    p.add_argument("--resume", action="store_true", help="continue from the checkpoint in --out")
    p.add_argument("--force", action="store_true", help="start afresh over a checkpoint in --out (it is lost)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_train)

    p = sub.add_parser("replicate", help="reproduce the paper's Figures 2-6 and test its claims",
                       description="Train Q-learning, Sarsa (n = 5, 10; three epsilon schedules) and Dyna-Q "
                                   "over seeds in parallel; write episodes.csv, traces.csv, run.json, "
                                   "fig2..fig6 and report.md with a computed verdict per claim.")
    _common(p, "results/paper")
    p.add_argument("--variant", action="append", metavar="KEY=VALUE",
                   help="one reading of the paper: epsilon_per=episode|step, traffic=fixed|redraw, "
                        "on_collision=terminate|continue, speed_units=normalised|mps, "
                        "relative_speed=absolute|signed, any learner option (q_init=-100, planning_steps=2; "
                        "the runs whose learner has it), or any scenario field section.field=value (repeatable)")
    p.add_argument("--engine", default="auto", choices=["auto", "compiled", "env"],
                   help="compiled: each run in one compiled call; env: through the PettingZoo env (the same "
                        "bits, slower); auto (default): compiled wherever it applies")
    p.set_defaults(func=_cmd_replicate)
    p = sub.add_parser("readings", aliases=["sensitivity"], help="the rule's default reading, and the claims "
                       "under every reading of the paper",
                       description="Apply the rule that picks the default reading (README, 'Readings'), then run "
                                   "the replication under every alternative reading one at a time and under the "
                                   "full cross of the choices that move the baseline most. Resumable (one SQLite "
                                   "store); writes readings.md, readings.csv, readings.json and readings.png.")
    _common(p, "results/readings")
    p.add_argument("--quick", action="store_true", help="3 seeds x 40 episodes, 4 candidates, a 2-choice cross "
                                                       "(what CI runs)")
    p.add_argument("--backend", default="local", choices=["local", "ray"], help="local process pool or Ray")
    p.set_defaults(func=_cmd_readings)
    p = sub.add_parser("sweep", help="a resumable sweep over scenario fields, into SQLite",
                       description="Train over the cross product of every --set x algorithms x seeds; one "
                                   "row per episode into an SQLite database. Rerun with the same arguments to "
                                   "resume: done cells are skipped, unfinished and failed ones rerun.")
    p.add_argument("--scenario", default="paper-n5", help="built-in name or TOML path (default paper-n5)")
    p.add_argument("--set", action="append", metavar="SECTION.FIELD=V1,V2",
                   help="a swept scenario field and its values, e.g. --set comms.channel.loss=0,0.3,0.6 (repeatable)")
    p.add_argument("--seeds", type=int, default=10, help="seeds per cell (default 10)")
    p.add_argument("--episodes", type=int, default=200, help="episodes per cell (default 200)")
    p.add_argument("--algorithms", default="sarsa", help="comma-separated (default sarsa)")
    p.add_argument("--db", default="results/sweep.sqlite", help="SQLite database (default results/sweep.sqlite)")
    p.add_argument("--backend", default="local", choices=["local", "ray"], help="local process pool or Ray")
    p.add_argument("--ray-address", default=None, help="an existing Ray cluster (default: start one locally)")
    p.add_argument("--workers", type=workers_arg, default=None, help="processes (default: one per core)")
    p.add_argument("--append", action="store_true", help="add these cells to a database of another sweep")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_sweep)
    from .study import names as study_names

    p = sub.add_parser("study", help="a study defined by a data file, e.g. comm-degradation",
                       description="Run a study's sweeps and brackets (resumable, one SQLite database per "
                                   "sweep), then write its figures and report.md.")
    p.add_argument("name", choices=study_names(), help="the study")
    p.add_argument("--quick", action="store_true", help="the study's small version (what CI runs)")
    p.add_argument("--out", default="results/comm", help="output folder (default results/comm)")
    p.add_argument("--backend", default="local", choices=["local", "ray"], help="local process pool or Ray")
    p.add_argument("--workers", type=workers_arg, default=None, help="processes (default: one per core)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_study)
    p = sub.add_parser("export", help="a sweep database as tidy CSV",
                       description="Write every episode of a sweep database, with its parameters, as CSV.")
    p.add_argument("--db", required=True, help="SQLite database written by marl-highway sweep")
    p.add_argument("--csv", required=True, help="output CSV path")
    p.set_defaults(func=_cmd_export)


def _common(p, out: str) -> None:
    from .replicate import DEFAULT_SEEDS

    p.add_argument("--seeds", type=int, default=DEFAULT_SEEDS,
                   help=f"seeds per configuration (default {DEFAULT_SEEDS}: power 0.8 for a medium paired effect)")
    p.add_argument("--episodes", type=int, default=200, help="episodes per run (default 200)")
    p.add_argument("--out", default=out, help=f"output folder (default {out})")
    p.add_argument("--workers", type=workers_arg, default=None,
                   help="threads for compiled runs, else processes (default: one per core)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


REGISTER = [register]
