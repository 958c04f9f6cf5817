"""Time of the whole planning pipeline and of each stage, on the bundled robots' default tasks.

The 3PRRR's variants on the pick-and-place, and the spatial hexapod's (6-UPS, 6-PUPS) on its
turn task (6 task coordinates with a rotation vector; the 6-PUPS has 6 redundant carriages), and
the test Delta's PRUU+2RUU (tests/data/delta/) on its pick-and-place, written with revolute
joints only ("Delta") and with its platform on a floating joint ("Delta-float"), with the ratio
of their median totals (issue 14's target: within 2x), and in Gepetto's format with S-S rods
("Delta-S-S"); its non-redundant 3RUU written the same three ways.

Run: python benchmarks/bench_pipeline.py [--repeats N] [--glibc-defaults]. Prints a table
per variant (median over the repeats, and the best total); asserts nothing about time. The
allocator is set as ``redres plan`` sets it (:func:`redres.allocator.keep_freed_memory`)
unless ``--glibc-defaults``. The paper's figure to compare with: about 1.5 s for the whole
scheme (MATLAB, desktop i5 at 2.9 GHz).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import redres
from redres.allocator import keep_freed_memory
from redres.exceptions import RedresError
from redres.planning import plan

ROBOTS = {"3RRR": "3prrr", "PRRR+2RRR": "3prrr", "2PRRR+RRR": "3prrr", "3PRRR": "3prrr",
          "6-UPS": "hexapod", "6-PUPS": "hexapod"}
"""Variant -> bundled robot."""
DELTA = Path(__file__).resolve().parent.parent / "tests" / "data" / "delta"
DELTAS = {"Delta": ("PRUU+2RUU", "leg"), "Delta-float": ("PRUU+2RUU", "floating"),
          "Delta-S-S": ("PRUU+2RUU", "spherical"), "3RUU": ("3RUU", "leg"), "3RUU-float": ("3RUU", "floating"),
          "3RUU-S-S": ("3RUU", "spherical")}
"""The test Delta -> its xacro's variant and platform arguments ("spherical": the Gepetto-format
folders, two S-S rods per leg); the 3RUU ones have no redundancy (their plans are the inverse
kinematics alone), all on the Delta's pick-and-place with its plan.toml."""
SPHERICAL = {"3RUU": "spherical", "PRUU+2RUU": "spherical_carriage"}


def _load(variant: str):
    if variant not in DELTAS:
        return redres.load(ROBOTS[variant], variant=variant)
    delta_variant, platform = DELTAS[variant]
    if platform == "spherical":
        return redres.load(DELTA / SPHERICAL[delta_variant])
    return redres.load(DELTA / "delta.urdf.xacro", trust_xacro=True, variant=delta_variant, platform=platform)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--variants", nargs="*", default=list(ROBOTS) + list(DELTAS),
                        choices=list(ROBOTS) + list(DELTAS))
    parser.add_argument("--glibc-defaults", action="store_true", help="leave the allocator as it is")
    args = parser.parse_args()
    kept = False if args.glibc_defaults else keep_freed_memory()
    print(f"allocator: {'freed memory kept for reuse' if kept else 'as the process started'}; "
          f"medians of {args.repeats} runs [ms]")
    print(f"{'variant':<11} {'load [ms]':>9} {'gradient proj.':>15} {'smoothing':>10} {'inverse kin.':>13} "
          f"{'indicators+rest':>16} {'total [ms]':>11} {'best total':>11}  smoothing method / iterations")
    totals: dict[str, float] = {}
    for variant in args.variants:
        start = time.perf_counter()
        robot = _load(variant)
        load_ms = (time.perf_counter() - start) * 1e3
        rows = []
        for _ in range(args.repeats):
            start = time.perf_counter()
            try:
                result = (plan(robot, DELTA / "tasks" / "pick_and_place.toml", DELTA / "plan.toml")
                          if variant in DELTAS else plan(robot))
            except RedresError as error:
                print(f"{variant:<11} cannot be planned with the default weights: {error}")
                break
            total = time.perf_counter() - start
            timing = result.meta["timing"]
            rows.append([timing["gradient_projection"], timing["smoothing"], timing["inverse_kinematics"],
                         total - timing["gradient_projection"] - timing["smoothing"] - timing["inverse_kinematics"],
                         total])
        if not rows:
            continue
        median = np.median(np.array(rows), axis=0) * 1e3
        totals[variant] = median[4]
        best = min(row[4] for row in rows) * 1e3
        smoothing = result.meta["smoothing"]
        print(f"{variant:<11} {load_ms:>9.0f} {median[0]:>15.1f} {median[1]:>10.1f} {median[2]:>13.1f} "
              f"{median[3]:>16.1f} {median[4]:>11.1f} {best:>11.1f}  "
              f"{smoothing.get('method')} / {smoothing.get('iterations')}")

    for spatial in ("6-UPS", "6-PUPS"):
        if {spatial, "3PRRR"} <= set(totals):
            print(f"{spatial} / 3PRRR (median totals): {totals[spatial] / totals['3PRRR']:.1f}")
    if {"Delta", "Delta-float"} <= set(totals):
        print(f"Delta-float / Delta (median totals): {totals['Delta-float'] / totals['Delta']:.2f}")


if __name__ == "__main__":
    main()
