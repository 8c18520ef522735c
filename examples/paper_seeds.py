"""The paper's configuration and its one-module variants over seeds, as in docs/paper-mapping.md.

    python examples/paper_seeds.py [--seed-count 10] [--out runs/paper-seeds]

Prints one row per variant: how often the final greedy episode reaches the goal without a
collision, the share of training rounds that reach it, mean steps of rounds 1-5 and 16-20,
and how often the last training round reaches it. Takes about 3 s per run on one core.
"""

from __future__ import annotations

import argparse
import statistics

import opnav

VARIANTS = {
    "paper": {},
    "table1-signed": {"state_editor": "table1-signed"},
    "progress evaluator": {"evaluator": "progress"},
    "progress + table1-signed": {"evaluator": "progress", "state_editor": "table1-signed"},
    "random selector": {"selector": "random"},
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed-count", type=int, default=10, help="seeds 0..N-1")
    ap.add_argument("--out", default="runs/paper-seeds")
    args = ap.parse_args()
    print(
        "| variant | greedy: goal, no collision | training rounds at goal | steps, rounds 1-5 | steps, rounds 16-20 | "
        "last round at goal | last round collisions (median) |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for name, components in VARIANTS.items():
        rows = []
        for seed in range(args.seed_count):
            result = opnav.run(None, seed=seed, out=args.out, name=f"{name.replace(' ', '')}-s{seed}", **components)
            train = [e for e in result.episodes if e.phase == "train"]
            ev = result.summary["evaluation"]
            rows.append(
                (
                    ev["success"] and ev["collisions"] == 0,
                    result.summary["training"]["success_rate"],
                    statistics.mean(e.steps for e in train[:5]),
                    statistics.mean(e.steps for e in train[-5:]),
                    train[-1].reached,
                    train[-1].collisions,
                )
            )
        n = len(rows)
        print(
            f"| {name} | {sum(r[0] for r in rows)}/{n} | {100 * statistics.mean(r[1] for r in rows):.0f}% | "
            f"{statistics.mean(r[2] for r in rows):.0f} | {statistics.mean(r[3] for r in rows):.0f} | "
            f"{sum(r[4] for r in rows)}/{n} | {statistics.median(r[5] for r in rows):.0f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
