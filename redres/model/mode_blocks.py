"""The working mode's blocks: the square blocks of the inverse-kinematics Jacobian whose
determinants' signs make the working mode, found once at load time (:func:`find_mode_blocks`):
the diagonal blocks of its block-triangular form and, where one of them couples several legs
through a platform, each leg's point block (:func:`leg_point_blocks`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .analysis import JointSets, VelocityLayout, rank, velocity_joint_ids, velocity_joint_names
from .kinematics_data import KinematicsData
from .structure import maximum_matching, strong_components


@dataclass(frozen=True)
class ModeBlock:
    """A square block of the inverse-kinematics Jacobian whose determinant's sign is part of the
    working mode: a diagonal block of its block-triangular form or, where such a block holds
    several legs coupled through a platform, one leg's point block (``cut`` set; see
    :func:`find_mode_blocks`).

    Attributes:
        rows: Row indices in the stacked (loop rows, task rows) system.
        columns: Column indices among the inverse kinematics' unknown velocities.
        joints: Names of the joints of ``columns``.
        cut: For a leg's point block, the loop cut whose point it is; None for a diagonal block.
    """

    rows: np.ndarray
    columns: np.ndarray
    joints: tuple[str, ...]
    cut: str | None = None


def _branches(model: pin.Model) -> np.ndarray:
    """The branch of each joint id: the id of the joint below the universe that supports it (0 for
    the universe). The legs of a parallel robot, and a floating platform, are branches of its tree."""
    branch = np.zeros(model.njoints, dtype=int)
    for index in range(1, model.njoints):
        parent = model.parents[index]
        branch[index] = index if parent == 0 else branch[parent]
    return branch


def find_mode_blocks(data: KinematicsData, joints: JointSets, layout: VelocityLayout,
                     samples: list[np.ndarray]) -> list[ModeBlock]:
    """The blocks whose determinants' signs are the working mode.

    First the diagonal blocks of the inverse-kinematics Jacobian's block-triangular form (strongly
    connected components of its sparsity pattern at the samples, after a maximum matching), in the
    order of their first column, each block's rows and columns in increasing order. Then, for each
    such block that holds several legs (branches of the tree other than the one carrying the task
    frame, e.g. the three legs of a Delta coupled through its platform), one point block per
    loop cut of those legs (:func:`leg_point_blocks`), so that a leg cannot change its branch
    unseen while another one changes too and the block's sign stays."""
    unknown_v = layout.unknown_v
    matrices = [data.equations.system(data.states(q[None]))[1][0][:, unknown_v] for q in samples]
    pattern = np.any([np.abs(matrix) > 1e-9 for matrix in matrices], axis=0)
    matching = maximum_matching(pattern)
    # matching[row] = column; edges column -> columns that the row matched to it touches
    row_of = np.empty(len(matching), dtype=int)
    row_of[matching] = np.arange(len(matching))
    graph = pattern[row_of].astype(int)
    velocity_joints = velocity_joint_names(data.model)  # a spherical joint has three columns, one name
    blocks = []
    for columns in strong_components(graph):
        if layout.task_columns is not None and np.isin(unknown_v[columns], layout.task_columns).all():
            continue  # task coordinates that are tree joints: a constant block, never singular
        names = tuple(dict.fromkeys(velocity_joints[unknown_v[c]] for c in columns))
        blocks.append(ModeBlock(rows=np.sort(row_of[columns]), columns=columns, joints=names))
    return blocks + leg_point_blocks(data, layout, blocks, pattern, matrices)


def leg_point_blocks(data: KinematicsData, layout: VelocityLayout, blocks: list[ModeBlock], pattern: np.ndarray,
                     matrices: list[np.ndarray]) -> list[ModeBlock]:
    """One leg's point block per loop cut of the legs of the diagonal ``blocks`` that hold several legs.

    A leg is a branch of the tree (:func:`_branches`) other than the branch that carries the task
    frame (the platform's, the hub). The point block of a cut between a leg and the hub (or
    another leg) is the square block of the cut's translation rows (the cut point's position)
    against the leg's unknowns that move that point: the Jacobian of the leg's serial chain up to
    the cut point. Its determinant vanishes only where that chain cannot move the point in some
    direction (the leg's own singularity, e.g. a Delta's arm and rod in line), and its sign is
    the leg's branch (the elbow out or in). A cut whose block is not square (the point moved by
    more joints than it has translation rows), or is singular at a sample, gets none; the diagonal
    block's sign still holds for it. The leg that carries the task frame has no cut of its own,
    and is checked by its diagonal block only.

    Args:
        blocks: The diagonal blocks; pattern: the Jacobian's sparsity at the samples (rows, unknown);
        matrices: the Jacobian at each sample (rows, unknown).
    """
    model, unknown_v = data.model, layout.unknown_v
    branch_of_joint = _branches(model)
    branch = branch_of_joint[velocity_joint_ids(model)[unknown_v]]  # of each unknown column
    hub = branch_of_joint[model.frames[data.frames[0]].parentJoint]  # frame 0 is the task frame
    coupled = [b for b in blocks if len(set(branch[b.columns].tolist()) - {hub}) >= 2]
    coupled_rows = np.concatenate([b.rows for b in coupled]) if coupled else np.zeros(0, dtype=int)
    velocity_joints = velocity_joint_names(model)
    legs, start = [], 0
    for loop in data.equations.loops:
        rows = start + np.flatnonzero(loop.kept < 3)  # the kept translation rows, in the stacked system
        start += len(loop.kept)
        sides = [branch_of_joint[model.frames[frame].parentJoint] for frame in (loop.child_frame, loop.parent_frame)]
        leg = next((side for side in sides if side not in (0, hub)), None)
        if leg is None or not np.isin(rows, coupled_rows).any():
            continue
        columns = np.flatnonzero((branch == leg) & pattern[rows].any(axis=0))
        if len(columns) != len(rows) or any(rank(m[np.ix_(rows, columns)]) < len(rows) for m in matrices):
            continue
        if any(np.array_equal(b.rows, rows) and np.array_equal(b.columns, columns) for b in blocks):
            continue  # already a diagonal block
        names = tuple(dict.fromkeys(velocity_joints[unknown_v[c]] for c in columns))
        legs.append(ModeBlock(rows=rows, columns=columns, joints=names, cut=loop.name))
    return legs
