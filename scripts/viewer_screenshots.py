"""Make the viewer's pictures in docs/images: the 3PRRR mid-plan, and the 3RRR beside the 3PRRR
where the 3RRR comes nearest a type-II singularity, platforms coloured by 1/cond(A).

    .venv/bin/python scripts/viewer_screenshots.py [folder]   (default docs/images)
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

import redres
from redres import viewer
from redres.viewer.layout import side_by_side
from redres.viewer.screenshot import screenshot


def picture(robots, plans, index: int, out: Path) -> Path:
    """The robots at step ``index`` of their plans, their paths drawn, as a PNG at ``out``."""
    with viewer.ViewerServer() as server, tempfile.TemporaryDirectory() as folder:
        for scene, plan in zip(side_by_side(robots, server.visualizer), plans):
            scene.draw_path(plan.q)
            scene.show(plan.q[index], plan.type2[index])
        page = viewer.write_html(server.visualizer, Path(folder) / "page.html")
        return screenshot(page, out, size=(1000, 700))


def main(folder: Path) -> None:
    robots = {v: redres.load("3prrr", variant=v) for v in ("3RRR", "3PRRR")}
    plans = {v: redres.plan(robot) for v, robot in robots.items()}
    middle = len(plans["3PRRR"].t) // 2
    print("wrote", picture([robots["3PRRR"]], [plans["3PRRR"]], middle, folder / "viewer_3prrr_mid_plan.png"),
          f"(t = {plans['3PRRR'].t[middle]:.3f} s, 1/cond(A) = {plans['3PRRR'].type2[middle]:.3g})")
    worst = int(np.argmin(plans["3RRR"].type2))
    print("wrote", picture(list(robots.values()), list(plans.values()), worst, folder / "viewer_3rrr_3prrr.png"),
          f"(t = {plans['3RRR'].t[worst]:.3f} s, 1/cond(A) = {plans['3RRR'].type2[worst]:.3g} and "
          f"{plans['3PRRR'].type2[worst]:.3g})")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("docs/images"))
