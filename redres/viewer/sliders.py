"""Interactive inspection: sliders in the browser for the redundant joints and the task
coordinates, moving the closed mechanism through the inverse kinematics.

The sliders are meshcat's own controls (its JavaScript ``set_control``); moving one sends
its value back over the page's websocket to :mod:`redres.viewer.bridge`, from which
:meth:`Sliders.poll` collects it. Each change is solved by the robot's inverse kinematics
from the configuration shown (so the working mode is kept); the mechanism is redrawn, its
platform coloured, and a ``status`` line shows 1/cond(A) or why the pose cannot be
reached (the mechanism then stays where it was).
"""

from __future__ import annotations

import json
import time

import numpy as np

from ..exceptions import RedresError
from .scene import RobotScene
from .server import ViewerServer

POLL_PERIOD = 0.05  # [s] between two looks at the sliders
ANGLE_RANGE = 0.5  # [rad] either side of the start, for angular task coordinates
LENGTH_RANGE = 0.25  # either side of the start, as a fraction of the robot's size, for the others
STEP = 1e-4  # [m or rad] slider resolution
STATUS = "status"


def _callback(name: str) -> str:
    """The JavaScript run in the page when slider ``name`` moves: send its value to the server."""
    return (f"(value) => this.connection.send(JSON.stringify("
            f"{{type: 'control', name: {json.dumps(name)}, value: value}}))")


class Sliders:
    """Sliders for one robot's redundant joints and task coordinates, at a pose to start from.

    Args:
        server: The started server the scene is drawn in.
        scene: The robot's scene.
        q: The assembled configuration to start from (default: home).
    """

    def __init__(self, server: ViewerServer, scene: RobotScene, q: np.ndarray | None = None):
        self.server, self.scene = server, scene
        robot = scene.robot
        self.q = np.array(robot.q_home if q is None else q, dtype=float)
        self.pose = np.atleast_1d(robot.pose(self.q)).astype(float)
        self.redundant = np.atleast_1d(robot.redundant(self.q)).astype(float)
        self.names = list(robot.redundant_names) + [f"task {name}" for name in robot.task_coordinates]
        limits = []
        for name in robot.redundant_names:
            index = robot.model.joints[robot.model.getJointId(name)].idx_q
            limits.append((robot.lower[index], robot.upper[index]))
        for name, value in zip(robot.task_coordinates, self.pose):
            half = ANGLE_RANGE if name.startswith("r") else LENGTH_RANGE * scene.size
            limits.append((value - half, value + half))
        for name, value, (low, high) in zip(self.names, self.values, limits):
            server.send("set_control", name, callback=_callback(name), value=float(value), min=float(low),
                        max=float(high), step=STEP)
        self._show()

    @property
    def values(self) -> np.ndarray:
        """The sliders' values: the redundant joints, then the task coordinates (SI)."""
        return np.concatenate([self.redundant, self.pose])

    def apply(self, events: dict[str, float]) -> bool:
        """Move to the sliders' new values (name -> value); return whether the mechanism moved."""
        values = self.values
        for name, value in events.items():
            if name in self.names:
                values[self.names.index(name)] = float(value)
        if np.array_equal(values, self.values):
            return False
        count = len(self.redundant)
        try:
            q = self.scene.robot.inverse_kinematics(values[count:], values[:count], q_guess=self.q)
        except RedresError as error:
            self._status(f"not reached: {error}")
            return False
        self.q, self.redundant, self.pose = q, values[:count], values[count:]
        self._show()
        return True

    def poll(self) -> bool:
        """Apply the sliders moved in the browser since the last poll; return whether the mechanism moved."""
        events = self.server.control_events()
        return self.apply(events) if events else False

    def run(self, period: float = POLL_PERIOD) -> None:
        """Follow the sliders until interrupted (Ctrl-C)."""
        while True:
            self.poll()
            time.sleep(period)

    def _show(self) -> None:
        inverse_condition = float(self.scene.robot.singularity_indicators(self.q)["type2"])
        self.scene.show(self.q, inverse_condition)
        self._status(f"1/cond(A) = {inverse_condition:.4g}")

    def _status(self, text: str) -> None:
        self.server.send("set_control", STATUS, callback="() => {}", value=text)
