"""``marl-highway replicate`` and ``marl-highway sensitivity``."""

from __future__ import annotations

import argparse
import shlex
from pathlib import Path

from .io import write_atomic, write_csv

SENSITIVITY_VARIANTS = [{}, {"epsilon_per": "step"}, {"on_collision": "continue"}, {"speed_units": "mps"},
                        {"traffic": "redraw"}, {"relative_speed": "signed"}]


def _command(args: argparse.Namespace) -> str:
    return "marl-highway " + " ".join(shlex.quote(a) for a in args.argv)


def _variants(pairs: list[str] | None) -> dict:
    from ..cli import parse_value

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
                        workers=args.workers, progress=not args.quiet, command=_command(args))
    print(f"{len(results.episodes)} episodes in {results.meta['wall_s']} s -> {args.out}/ "
          "(episodes.csv, traces.csv, run.json, fig2..fig6, report.md)")
    for c in paper_claims(results):
        print(f"  {c['verdict']:<14} {c['claim']}")
    return 0


def _cmd_sensitivity(args: argparse.Namespace) -> int:
    from .claims import paper_claims
    from .replicate import replicate

    out = Path(args.out)
    names, table = [], {}
    for variant in SENSITIVITY_VARIANTS:
        name = ",".join(f"{k}={v}" for k, v in variant.items()) or "defaults"
        names.append(name)
        sub = out / (name.replace("=", "-").replace(",", "_"))
        results = replicate(sub, seeds=args.seeds, episodes=args.episodes, variants=variant, workers=args.workers,
                            progress=not args.quiet, command=_command(args))
        for c in paper_claims(results):
            table.setdefault(c["claim"], {})[name] = c["verdict"]
        print(f"{name}: done in {results.meta['wall_s']} s")
    rows = [[claim] + [table[claim][n] for n in names] for claim in table]
    write_csv(out / "sensitivity.csv", ["claim"] + names, rows)
    md = ["# Which of the paper's claims hold under which reading", "",
          f"Command: `{_command(args)}`; {args.seeds} seeds x {args.episodes} episodes per configuration. "
          "Each column changes one reading from the defaults (README, interpretation table); each cell is "
          "the verdict computed in that column's `report.md`.", "",
          "| claim | " + " | ".join(names) + " |", "|---" * (len(names) + 1) + "|"]
    md += ["| " + " | ".join(r) + " |" for r in rows]
    write_atomic(out / "sensitivity.md", "\n".join(md) + "\n")
    print(f"-> {out}/sensitivity.md")
    return 0


def register(sub) -> None:
    p = sub.add_parser("replicate", help="reproduce the paper's Figures 2-6 and test its claims",
                       description="Train Q-learning, Sarsa (n = 5, 10; three epsilon schedules) and Dyna-Q "
                                   "over seeds in parallel; write episodes.csv, traces.csv, run.json, "
                                   "fig2..fig6 and report.md with a computed verdict per claim.")
    _common(p, "results/paper")
    p.add_argument("--variant", action="append", metavar="KEY=VALUE",
                   help="one reading of the paper: epsilon_per=episode|step, traffic=fixed|redraw, "
                        "on_collision=terminate|continue, speed_units=normalised|mps, "
                        "relative_speed=absolute|signed, or any scenario field section.field=value (repeatable)")
    p.set_defaults(func=_cmd_replicate)
    p = sub.add_parser("sensitivity", help="run the claims under each main reading of the paper",
                       description="Replicate under the defaults and under each alternative reading "
                                   "(one at a time); write sensitivity.md/.csv: which claims hold where.")
    _common(p, "results/sensitivity")
    p.set_defaults(func=_cmd_sensitivity)


def _common(p, out: str) -> None:
    p.add_argument("--seeds", type=int, default=10, help="seeds per configuration (default 10)")
    p.add_argument("--episodes", type=int, default=200, help="episodes per run (default 200)")
    p.add_argument("--out", default=out, help=f"output folder (default {out})")
    p.add_argument("--workers", type=int, default=None, help="processes (default: one per core)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


REGISTER = [register]
