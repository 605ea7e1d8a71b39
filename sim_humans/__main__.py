"""`python -m sim_humans TASK N OUT_DIR`: write a simulated demonstration set to disk."""
from __future__ import annotations

import argparse

from .operator import TASKS, TRANSITIONS, generate, generate_heldout, write_set
from .population import POPULATIONS


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sim_humans", description=__doc__)
    ap.add_argument("task", choices=TASKS)
    ap.add_argument("n", type=int)
    ap.add_argument("out_dir")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--format", choices=("text", "yaml"), default="text")
    ap.add_argument("--max-prompts", type=int, default=4)
    ap.add_argument("--items", type=int, default=6)
    ap.add_argument("--retracts", type=int, default=3, help="handover: give up after the k-th Retract_Arm")
    ap.add_argument("--population", choices=POPULATIONS, default="default")
    ap.add_argument("--heldout", type=int, default=0, metavar="M",
                    help="also write M sessions with unseen patterns to OUT_DIR/../heldout-<name>")
    args = ap.parse_args(argv)
    extra = {"retracts": args.retracts} if args.task == "handover" else {}
    demos = generate(args.task, args.n, args.seed, args.max_prompts, args.items,
                     population=args.population, **extra)
    write_set(demos, args.out_dir, args.format, TRANSITIONS[args.task])
    if args.heldout:
        from pathlib import Path
        out = Path(args.out_dir)
        held = generate_heldout(args.task, args.heldout, args.seed + 1, demos,
                                args.max_prompts, args.items, population=args.population, **extra)
        write_set(held, out.parent / f"heldout-{out.name}", args.format, TRANSITIONS[args.task])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
