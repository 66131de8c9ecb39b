"""Multi-run's contact look-ahead and solver backend, judged on nearby problems rather than on one path.

Each paper case is copied ``--copies`` times with its targets moved 0.5 mm in random (seeded) directions, which is
far inside the 1 mm target tolerance; every setting runs on the same copies. Prints one table per setting (time
percentiles, the spread of rounds and of objectives), as ``posture bench --nearby`` does for the default.

    .venv/bin/python scripts/lookahead_study.py [--copies 20] [--lookahead 0 0.25 0.5 0.75 1]
"""

from __future__ import annotations

import argparse

from harness import bench
from harness.cases import CASES, load_source
from optim.multirun import AvoidanceOptions
from optim.solver import SolverOptions


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--copies", type=int, default=20)
    ap.add_argument("--lookahead", type=float, nargs="+", default=[0.0, 0.25, 0.5, 0.75, 1.0])
    ap.add_argument("--slsqp", action="store_true", help="also the paper's method with SLSQP in every round")
    args = ap.parse_args()
    scenes = {c: load_source(c).build() for c in CASES}
    settings = [(f"contact look-ahead {k:g}", AvoidanceOptions(contact_lookahead=k)) for k in args.lookahead]
    if args.slsqp:
        settings.append(
            ("look-ahead 0, SLSQP throughout", AvoidanceOptions(contact_lookahead=0.0, solver=SolverOptions("slsqp")))
        )
    for label, options in settings:
        rows = bench.run_nearby(scenes, options, instances=args.copies)
        print(f"### {label}\n\n{bench.nearby_markdown(rows)}", flush=True)


if __name__ == "__main__":
    main()
