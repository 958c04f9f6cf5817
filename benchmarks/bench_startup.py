"""Start-up: ``redres plan 3prrr --out plan.npz`` end to end against ``python -c "import numpy, pinocchio"``.

Run: python benchmarks/bench_startup.py [--repeats N]. Runs the two commands alternately, N
times each (the machine may be loaded: side by side, in one run), and prints their medians and
the ratio; then, inside fresh processes, the medians of ``import redres``, ``redres.load("3prrr")``
(its expanded xacro cached on disk, as after a first load) and the first and second plans. The
first load after installing, with an empty xacro cache, is timed apart. Asserts nothing.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

BASELINE = [sys.executable, "-c", "import numpy, pinocchio"]
INSIDE = """
import json, time
start = time.perf_counter()
import redres
imported = time.perf_counter()
robot = redres.load("3prrr")
loaded = time.perf_counter()
redres.plan(robot)
first = time.perf_counter()
redres.plan(robot)
second = time.perf_counter()
print(json.dumps([imported - start, loaded - imported, first - loaded, second - first]))
"""


def _command() -> list[str]:
    """``redres`` as installed beside this Python (its console script), else ``python -m redres.cli``."""
    script = Path(sys.executable).with_name("redres")
    return [str(script)] if script.is_file() else [sys.executable, "-m", "redres.cli"]


def _seconds(command: list[str], environment: dict[str, str]) -> float:
    start = time.perf_counter()
    subprocess.run(command, check=True, capture_output=True, env=environment)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    folder = Path(tempfile.mkdtemp(prefix="redres-startup-"))
    environment = {**os.environ, "REDRES_CACHE_DIR": str(folder / "cache")}
    try:
        plan = _command() + ["plan", "3prrr", "--out", str(folder / "plan.npz")]
        cold_load = _seconds(plan, environment)  # fills the xacro cache
        baseline, redres_plan = [], []
        for _ in range(args.repeats):
            baseline.append(_seconds(BASELINE, environment))
            redres_plan.append(_seconds(plan, environment))
        inside = np.array([json.loads(subprocess.run([sys.executable, "-c", INSIDE], check=True, capture_output=True,
                                                     text=True, env=environment).stdout)
                           for _ in range(args.repeats)])
    finally:
        shutil.rmtree(folder)
    base, ours = float(np.median(baseline)), float(np.median(redres_plan))
    print(f"medians of {args.repeats} runs, alternating [s]")
    print(f"  python -c 'import numpy, pinocchio'   {base:6.3f}")
    print(f"  redres plan 3prrr --out plan.npz      {ours:6.3f}   ratio {ours / base:.2f} (target <= 2.5)")
    print(f"  the same, first run (empty xacro cache) {cold_load:6.3f}")
    medians = np.median(inside, axis=0)
    for name, value in zip(("import redres", "redres.load('3prrr')", "first plan", "second plan"), medians):
        print(f"  {name:<38}{value:6.3f}")


if __name__ == "__main__":
    main()
