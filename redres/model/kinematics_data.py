"""Per-call data of a closed-chain model: the frames evaluated, and the last answers reused.

The model (:class:`~redres.model.robot_model.RobotModel` and its equations) is built once and
never changes; what changes with use lives here, as Pinocchio keeps a ``Data`` beside its
``Model``: which frames the batched kinematics evaluates (the task and cut frames, and those a
caller tracks for :meth:`KinematicsData.frame_positions`), the frame states at the configurations
evaluated last, and the inverse kinematics' tangent maps at those states.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..exceptions import FrameNotFound
from .equations import ClosureEquations
from .tree_kinematics import FrameStates, TreeKinematics


class KinematicsData:
    """The batched kinematics of a model's frames and the answers it gave last.

    Args:
        model: The Pinocchio tree (cut frames added); read, never changed.
        task_frame: Id of the task frame.
        equations: The closure equations the kinematics serves (see :meth:`use`).
        source: The description file, for error messages.
    """

    def __init__(self, model: pin.Model, task_frame: int, equations: ClosureEquations, source: str):
        self.model = model
        self.source = source
        self.frames = [task_frame] + [f for loop in equations.loops for f in (loop.child_frame, loop.parent_frame)]
        self.slots = {frame: slot for slot, frame in reversed(list(enumerate(self.frames)))}  # frame id -> slot
        self.tracked: set[int] = set()  # slots whose positions' Jacobians frame_positions reads
        self.tracked_slots: dict[tuple[str, ...], np.ndarray] = {}  # frame_positions' slots per frame list
        self.maps: tuple | None = None  # (states, S^-1, Phi): the tangent maps at the states evaluated last
        self.use(equations)

    def use(self, equations: ClosureEquations) -> None:
        """Evaluate, from now on, the Jacobian rows that ``equations`` and the tracked frames read."""
        self.equations = equations
        self.tree = TreeKinematics(self.model, self.frames, equations.wanted_rows(len(self.frames), self.tracked))
        self.cache: FrameStates | None = None
        self.maps = None

    def states(self, q: np.ndarray) -> FrameStates:
        """Frame placements and Jacobians at configurations (N, nq); the last call's answer is reused."""
        if self.cache is not None and self.cache.q.shape == q.shape and np.array_equal(self.cache.q, q):
            return self.cache
        self.cache = self.tree.evaluate(q)  # its q is a copy of ours
        return self.cache

    def frame_ids(self, frames: list[str]) -> list[int]:
        """Ids of named frames.

        Raises:
            FrameNotFound: If a frame does not exist.
        """
        ids = []
        for frame in frames:
            if not self.model.existFrame(frame):
                raise FrameNotFound(f"frame {frame!r} does not exist", file=self.source)
            ids.append(self.model.getFrameId(frame))
        return ids

    def track_frames(self, frames: list[str]) -> None:
        """Evaluate ``frames`` with the kinematics from now on (for :meth:`frame_positions`).

        Raises:
            FrameNotFound: If a frame does not exist.
        """
        new: list[int] = []
        for frame in self.frame_ids(frames):
            if frame not in self.slots:
                # a frame placed like one already evaluated (a cut frame at a link's point) shares its slot
                same = [s for s, f in enumerate(self.frames) if self._same_place(f, frame)]
                if same:
                    self.slots[frame] = same[0]
                else:
                    self.slots[frame] = len(self.frames) + len(new)
                    new.append(frame)
        tracked = self.tracked | {self.slots[frame] for frame in self.frame_ids(frames)}
        if new or tracked != self.tracked:
            self.frames, self.tracked = self.frames + new, tracked
            self.use(self.equations)

    def _same_place(self, first: int, second: int) -> bool:
        """Whether two frames are on the same joint at the same placement."""
        a, b = self.model.frames[first], self.model.frames[second]
        return a.parentJoint == b.parentJoint and a.placement.isApprox(b.placement, 1e-12)

    def frame_positions(self, q: np.ndarray, frames: list[str]) -> tuple[np.ndarray, np.ndarray]:
        """World positions [m] of ``frames`` at configurations (N, nq) and their Jacobians.

        Returns:
            Positions (N, F, 3) and Jacobians (N, F, 3, nv).

        Raises:
            FrameNotFound: If a frame does not exist.
        """
        key = tuple(frames)
        if key not in self.tracked_slots:  # the slots of a frame list, once tracked, never change
            self.track_frames(frames)
            self.tracked_slots[key] = np.array([self.slots[f] for f in self.frame_ids(frames)], dtype=int)
        slots = self.tracked_slots[key]
        states = self.states(q)
        return states.positions[:, slots], states.jacobians[:, slots, :3]
