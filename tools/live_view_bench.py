#!/usr/bin/env python
"""The live view's cost to the loop, five runs with the page open and five without.

    python tools/live_view_bench.py [SCENARIO] [--repeats N] [--steps N]

By default `saurian hardware diagrams/hil_realtime.yaml --emulate --steps 20`,
five times without `--meshcat` and five times with it and its page open in
headless Chromium, in turn; prints a markdown table (each run, then each
group's median [min, max]) for docs/hardware.md, then what the live view adds
to each tick, measured in isolation (ns). Run it on a quiet machine:
see `saurian_drake.experiments.live_view_bench`.
"""

import argparse
import sys
from pathlib import Path

from saurian_drake.experiments.live_view_bench import live_view_bench, snapshot_cost, table_lines

ROOT = Path(__file__).resolve().parent.parent


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", nargs="?", default=str(ROOT / "diagrams" / "hil_realtime.yaml"))
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--steps", type=int, default=20)
    args = parser.parse_args()
    runs = live_view_bench(
        args.scenario,
        repeats=args.repeats,
        steps=args.steps,
        progress=lambda r: print(
            f"  run with the page {'open' if r['page'] else 'closed'}: {r}", file=sys.stderr
        ),
    )
    command = (
        "python tools/live_view_bench.py"
        + ("" if args.scenario.endswith("diagrams/hil_realtime.yaml") else f" {args.scenario}")
        + (f" --repeats {args.repeats}" if args.repeats != 5 else "")
        + (f" --steps {args.steps}" if args.steps != 20 else "")
    )
    print("\n".join(table_lines(runs, command)))
    cost = snapshot_cost()
    print()
    print("What the live view adds to a tick, in isolation (ns, best of 5 x 100,000):")
    print()
    print("| " + " | ".join(cost) + " |")
    print("| " + " | ".join("---" for _ in cost) + " |")
    print("| " + " | ".join(f"{v:.0f}" for v in cost.values()) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
