"""Work of the planning pipeline as counts, which do not move with the machine's speed.

Run: python benchmarks/bench_counts.py [--variants 3PRRR ...]. On the default task of each
variant (the 3PRRR's pick-and-place, the hexapod's turn), plans once (after a warm-up plan)
and prints: evaluations of H by the gradient projection (inverse kinematics, J, dJ/dzeta and H in one batched call each) with the
configurations they covered, its finite-difference Hessian refreshes, the inverse kinematics'
batched Newton solves of the whole plan with their configurations, the batched
forward-kinematics calls outside them (the compiled Newton pass evaluates its frames itself)
and the Jacobian-variation calls, with their configurations (times directions), the
smoothing's iterations, and the minor page faults of the process
(with the allocator set as ``redres plan`` sets it). Timings on a shared machine move by
1.5x from minute to minute; these counts change only when the code does. Asserts nothing.
"""

from __future__ import annotations

import argparse
import functools
import importlib
import resource
from collections import Counter

import redres
from redres.allocator import keep_freed_memory
from redres.model import newton
from redres.model.tree_kinematics import TreeKinematics
from redres.planning import plan

VARIANTS = {"3RRR": "3prrr", "PRRR+2RRR": "3prrr", "2PRRR+RRR": "3prrr", "3PRRR": "3prrr",
            "6-UPS": "hexapod", "6-PUPS": "hexapod"}
"""Variant -> bundled robot (each on its default task)."""


def _counted(owner, name: str, counts: Counter, size, key: str | None = None) -> None:
    """Wrap ``owner.name`` (a class's method or a module's function) so that each call adds 1 to
    counts[key] and size(args) to counts[key + ' size'] (key: ``name`` by default)."""
    key = name if key is None else key
    method = getattr(owner, name)

    @functools.wraps(method)
    def wrapper(*args, **kwargs):
        counts[key] += 1
        counts[key + " size"] += size(*args, **kwargs)
        return method(*args, **kwargs)

    setattr(owner, name, wrapper)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variants", nargs="*", default=list(VARIANTS), choices=list(VARIANTS))
    args = parser.parse_args()
    keep_freed_memory()
    flow = importlib.import_module("redres.redundancy.flow").Flow
    counts: Counter = Counter()
    _counted(flow, "solve", counts, lambda self, zeta, *a, with_hessians=False, **k: len(zeta))
    _counted(flow, "hessians", counts, lambda self, q, gradients: len(q))
    _counted(newton, "solve", counts, lambda data, q, *args, **kwargs: len(q), key="newton")
    _counted(TreeKinematics, "evaluate", counts, lambda self, q: len(q))
    _counted(TreeKinematics, "jacobian_variation", counts,
             lambda self, states, velocity, rows=None: velocity.shape[0] * velocity.shape[1])
    print(f"{'variant':<11} {'H evaluations':>14} {'configurations':>15} {'Hessians':>9} {'IK solves':>10} "
          f"{'IK configs':>11} {'FK calls':>9} "
          f"{'FK configs':>11} {'variations':>11} {'var. configs':>13} {'knots':>6} {'smoothing it.':>14} "
          f"{'page faults':>12}")
    for variant in args.variants:
        robot = redres.load(VARIANTS[variant], variant=variant)
        plan(robot)  # warm-up: caches, first-use allocations
        counts.clear()
        faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
        result = plan(robot)
        faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt - faults
        reference = result.meta["gradient_projection"] or {}
        print(f"{variant:<11} {counts['solve']:>14} {counts['solve size']:>15} {counts['hessians']:>9} "
              f"{counts['newton']:>10} {counts['newton size']:>11} {counts['evaluate']:>9} {counts['evaluate size']:>11} {counts['jacobian_variation']:>11} "
              f"{counts['jacobian_variation size']:>13} {reference.get('knots', '-'):>6} "
              f"{result.meta['smoothing'].get('iterations') or '-':>14} {faults:>12}")


if __name__ == "__main__":
    main()
