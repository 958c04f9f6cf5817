"""The analysis of a closed chain at load time: joints, task, home, loop rows, idle freedoms, mobility.

From a :class:`~redres.model.description.RobotDescription`: the tree and its cuts, the actuated,
redundant and passive joints, the task frame and coordinates, the assembled home configuration;
then, at a few random assembled configurations, the structural rank of the loop constraints
(planar robots have rows that vanish identically) with an independent row set, the idle
freedoms (motions left free with the actuators locked and the task coordinates held, such as
the spin of a rod between two spherical joints: :func:`find_idle_freedoms`), the mobility
checked against the actuators, the idle freedoms and the task, and the velocity layout of the
inverse kinematics (the working mode's blocks are in :mod:`~redres.model.mode_blocks`). Each step
is a function; :class:`~redres.model.robot_model.RobotModel` runs them once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..exceptions import ClosureNotSatisfied, DescriptionError, FrameNotFound, JointNotFound, MobilityMismatch
from . import assembly, newton, turns
from .closure import LoopConstraint
from .description import RobotDescription
from .joint_substitution import open_missing_limits, substitute_joints
from .kinematics_data import KinematicsData
from .structure import null_space, pivoted_columns
from .task_coordinates import COORDINATES, TaskCoordinates

_RANK_SAMPLES = 4


@dataclass(frozen=True)
class Mobility:
    """Degrees of freedom of a closed-chain mechanism.

    Attributes:
        mechanism: DOF of the closed chain (nv minus the structural rank of the loops): the
            actuators plus the idle freedoms.
        end_effector: DOF of the task frame on the closed chain.
        actuators: Number of actuated joints.
        redundancy: Degree of kinematic redundancy (actuators - end_effector).
        idle: Number of idle freedoms (see :class:`IdleFreedom`).
    """

    mechanism: int
    end_effector: int
    actuators: int
    redundancy: int
    idle: int = 0


@dataclass(frozen=True)
class IdleFreedom:
    """A motion left free with every actuator locked and the task coordinates held.

    The spin of a rod between two spherical joints about its axis, or the gauge freedom of a 6D
    loop cut between two revolute joints on one axis: it moves no actuator and no task
    coordinate. The kinematics resolves it by holding one velocity coordinate per idle freedom,
    ``held``: Newton's steps never move it, so a 1-DOF held joint keeps the value of the
    configuration Newton starts from (the home configuration by default, the previous
    configuration along a path) and the other joints, the actuated ones and the task frame are
    those of the same mechanism written without the idle freedom.

    Attributes:
        held: The joint whose velocity coordinate is held; ``held_v``: that coordinate.
        joints: The joints that move along this freedom (the held one among them).
        motion: The joint velocities of the freedom at the home configuration with the held
            coordinate at unit rate and the other idle freedoms' held coordinates at rest (nv,).
    """

    held: str
    held_v: int
    joints: tuple[str, ...]
    motion: np.ndarray


@dataclass(frozen=True)
class JointSets:
    """The joints of a closed chain by role, with their velocity (``_v``) and configuration (``_q``) indices.

    Attributes:
        names: All joint names (the universe excluded), in Pinocchio's order.
        actuated_names, actuated_v, actuated_q, reductions: The actuators and their gear ratios.
        actuated_units: The unit of each actuator's position by name: "m" (prismatic) or "rad".
        redundant_names, redundant_v, redundant_q: The redundant actuators (the redundancy parameters).
        passive_names: The joints that are not actuated. locked_names: Joints locked by the variant.
    """

    names: list[str]
    actuated_names: list[str]
    actuated_v: np.ndarray
    actuated_q: np.ndarray
    reductions: np.ndarray
    actuated_units: dict[str, str]
    redundant_names: list[str]
    redundant_v: np.ndarray
    redundant_q: np.ndarray
    passive_names: list[str]
    locked_names: list[str]


@dataclass(frozen=True)
class TaskSpec:
    """The end-effector task: a frame and its coordinates.

    Attributes:
        frame: Task frame name; ``frame_id``: its id in the Pinocchio model.
        coordinates: Task coordinate names (among :data:`~redres.model.task_coordinates.COORDINATES`).
        measure: How they are measured (:class:`~redres.model.task_coordinates.TaskCoordinates`).
    """

    frame: str
    frame_id: int
    coordinates: list[str]
    measure: TaskCoordinates


@dataclass(frozen=True)
class VelocityLayout:
    """Index sets of the velocity columns that the kinematics solves for or eliminates.

    Attributes:
        unknown_v: The inverse kinematics' unknowns (all but the redundant and the held ones).
        passive_v: The forward kinematics' unknowns (the passive joints but the held ones).
        held_v: The coordinates held to resolve the idle freedoms (see :class:`IdleFreedom`).
        task_columns, task_signs: Where the task coordinates are tree joints (a planar platform on
            x, y, alpha joints), their columns and signs; else None.
        task_joint_names: Those joints' names (empty if none).
        elimination_v: The passive columns eliminated for A and B (the passive ones, less the task's).
        other_actuators, redundant_actuators: Actuator indices of the non-redundant and of the
            redundant actuators.
        other_rows: Positions of the non-redundant actuators' velocities among ``unknown_v``.
    """

    unknown_v: np.ndarray
    passive_v: np.ndarray
    held_v: np.ndarray
    task_columns: np.ndarray | None
    task_signs: np.ndarray | None
    task_joint_names: list[str]
    elimination_v: np.ndarray
    other_actuators: np.ndarray
    redundant_actuators: np.ndarray
    other_rows: np.ndarray


def rank(matrix: np.ndarray) -> int:
    """Numerical rank (singular values above 1e-9 of the largest, or of 1)."""
    if matrix.size == 0:
        return 0
    singular = np.linalg.svd(matrix, compute_uv=False)
    return int(np.sum(singular > 1e-9 * max(1.0, singular[0])))


def build_tree(description: RobotDescription, source: str) -> tuple[pin.Model, list[LoopConstraint]]:
    """The Pinocchio tree and its loop cuts (two frames added to the tree per cut).

    Raises:
        DescriptionError: Pinocchio cannot build the tree.
    """
    try:
        model = open_missing_limits(substitute_joints(pin.buildModelFromXML(description.urdf),
                                                      description.substitutions, source), description.joints)
    except (RuntimeError, ValueError) as error:
        raise DescriptionError(f"Pinocchio could not build the tree: {error}", file=source) from None
    return model, [LoopConstraint(spec, model, (1 + 2 * i, 2 + 2 * i)) for i, spec in enumerate(description.loops)]


def joint_id(model: pin.Model, name: str, element: str, source: str, actuated: bool = True) -> int:
    """The id of joint ``name``: a 1-DOF revolute or prismatic joint if ``actuated``, else any
    joint of one velocity (a 'continuous' one too).

    Raises:
        JointNotFound, DescriptionError: No such joint, or not of that kind.
    """
    if not model.existJointName(name):
        raise JointNotFound(f"joint {name!r} does not exist; joints are: {', '.join(list(model.names)[1:])}",
                            file=source, element=element)
    index = model.getJointId(name)
    joint = model.joints[index]
    if not actuated:
        if joint.nv != 1:
            raise DescriptionError(f"joint {name!r} has {joint.nv} velocities; a home value is given for a "
                                   "joint of one (revolute, prismatic or continuous)", file=source, element=element)
        return index
    if joint.nq != 1 or joint.nv != 1:
        raise DescriptionError(
            f"joint {name!r} has nq={joint.nq}, nv={joint.nv}; actuated and redundant joints must be "
            "1-DOF revolute or prismatic with limits (not 'continuous')", file=source, element=element)
    return index


def _prismatic(joint: pin.JointModel) -> bool:
    """Whether a 1-DOF joint translates (its position in m) rather than turns (in rad)."""
    return joint.shortname() in ("JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned")


def resolve_joints(model: pin.Model, description: RobotDescription, source: str) -> JointSets:
    """The joints by role.

    Raises:
        DescriptionError, JointNotFound: No actuators, an unknown or unsuitable joint.
    """
    if not description.actuators:
        raise DescriptionError("no actuators declared: add <transmission> elements (or name_mot)", file=source)
    ids = [joint_id(model, a.joint, f"<transmission> of joint {a.joint!r}", source) for a in description.actuators]
    actuated_names = [a.joint for a in description.actuators]
    if len(set(actuated_names)) != len(actuated_names):
        raise DescriptionError(f"a joint is actuated twice in {actuated_names}", file=source)
    actuated_v = np.array([model.joints[i].idx_v for i in ids])
    actuated_q = np.array([model.joints[i].idx_q for i in ids])
    redundant = list(description.redundant or [])
    for name in redundant:
        if name not in actuated_names:
            raise JointNotFound(f"redundant joint {name!r} is not an actuated joint ({', '.join(actuated_names)})",
                                file=source, element="<redres><redundant>")
    names = list(model.names)[1:]
    return JointSets(
        names=names, actuated_names=actuated_names, actuated_v=actuated_v, actuated_q=actuated_q,
        reductions=np.array([a.reduction for a in description.actuators]),
        actuated_units={name: "m" if _prismatic(model.joints[i]) else "rad" for name, i in zip(actuated_names, ids)},
        redundant_names=redundant,
        redundant_v=np.array([actuated_v[actuated_names.index(n)] for n in redundant], dtype=int),
        redundant_q=np.array([actuated_q[actuated_names.index(n)] for n in redundant], dtype=int),
        passive_names=[n for n in names if n not in actuated_names], locked_names=list(description.locked))


def resolve_task(model: pin.Model, description: RobotDescription, source: str) -> TaskSpec:
    """The task frame and coordinates.

    Raises:
        DescriptionError: No task, an unknown frame or unsupported coordinates.
    """
    frame, coordinates = description.task_frame, list(description.task_coordinates)
    if frame is None:
        raise DescriptionError("no end-effector task declared: add <redres><task frame=... "
                               "coordinates='x y rz'/></redres> (or task_frame in robot.yaml)", file=source)
    if not model.existFrame(frame):
        raise DescriptionError(f"task frame {frame!r} does not exist", file=source, element="<redres><task>")
    unknown = [c for c in coordinates if c not in COORDINATES]
    if unknown or not coordinates or len(set(coordinates)) != len(coordinates):
        raise DescriptionError(f"task coordinates {coordinates} must be distinct names among "
                               f"{', '.join(COORDINATES)}", file=source, element="<redres><task>")
    placement = {}
    reference = description.task_reference
    if reference is not None:
        if not model.existFrame(reference):
            raise FrameNotFound(f"task reference frame {reference!r} does not exist", file=source,
                                element="<redres><task>")
        fixed = model.frames[model.getFrameId(reference)]
        if fixed.parentJoint != 0:
            raise DescriptionError(f"task reference frame {reference!r} moves with joint "
                                   f"{model.names[fixed.parentJoint]!r}: it must be fixed to the world",
                                   file=source, element="<redres><task>")
        placement = dict(origin=fixed.placement.translation.copy(), axes=fixed.placement.rotation.copy())
    length = description.task_characteristic_length
    measure = TaskCoordinates(tuple(coordinates), reference, characteristic_length=1.0 if length is None else length,
                              **placement)
    return TaskSpec(frame=frame, frame_id=model.getFrameId(frame), coordinates=coordinates, measure=measure)


def worst_loop(data: KinematicsData, q: np.ndarray) -> str:
    """Which loop is open most at configuration ``q`` (nq,), and by how much [m, rad]."""
    states = data.states(q[None])
    loops = data.equations.loops
    norms = [np.linalg.norm(loop.residual(states.positions, states.rotations, full=True)) for loop in loops]
    worst = int(np.argmax(norms))
    return f"{loops[worst].name!r} open by {norms[worst]:.4g}"


def assemble_home(data: KinematicsData, joints: JointSets, description: RobotDescription, source: str) -> np.ndarray:
    """The home configuration: ``<home>`` values, then the passive joints closing the loops.

    A description that gives no home value to any actuator (Gepetto's files give none) whose
    loops cannot close so is mounted as Gepetto's tools mount it: the closed configuration
    nearest the home guess with every joint free (:func:`~redres.model.assembly.mount`).
    A configuration that closes the model's rows but not the cuts (a weld half a turn off) is
    not closed.

    Raises:
        DescriptionError: The loops cannot be closed there (names the loop most open).
    """
    model = data.model
    displacement = np.zeros(model.nv)  # from the neutral configuration, along each joint's velocity
    for name, value in description.home.items():
        displacement[model.joints[joint_id(model, name, "<redres><home>", source, actuated=False)].idx_v] = value
    q = pin.integrate(model, pin.neutral(model), displacement)
    passive = np.setdiff1d(np.arange(model.nv), joints.actuated_v)
    loops = data.equations.loops
    try:
        closed = newton.close(data, q, passive)[0]
        residual = assembly.open_by(model, loops, closed)
        if residual < 1e-9:
            return closed
    except ClosureNotSatisfied as error:
        residual = error.residual
    how = "after Newton with the actuators at their home values"
    if not set(joints.actuated_names) & set(description.home):
        try:
            closed = newton.close(data, assembly.mount(model, loops, q), passive)[0]
            return turns.nearest_turns(closed, q, turns.angle_coordinates(model), model.lowerPositionLimit,
                                       model.upperPositionLimit)
        except ClosureNotSatisfied as error:
            residual, how = error.residual, "with every joint free, from the home values"
    raise DescriptionError(
        f"the loops cannot be closed near the home configuration (residual {residual:.3g} {how}; worst loop "
        f"{worst_loop(data, q)}): check the <constraint> origins and the <redres><home> values", file=source)


def sample_configurations(data: KinematicsData, q_home: np.ndarray) -> list[np.ndarray]:
    """Home and a few random assembled configurations near it (seeded: the same every load)."""
    model = data.model
    generator = np.random.default_rng(0)
    samples = [q_home]
    for _ in range(50):
        if len(samples) == _RANK_SAMPLES:
            break
        q = pin.integrate(model, q_home, 0.05 * generator.standard_normal(model.nv))
        try:
            samples.append(newton.close(data, q, np.arange(model.nv))[0])
        except ClosureNotSatisfied:
            continue
    return samples


def select_rows(data: KinematicsData, samples: list[np.ndarray], source: str) -> np.ndarray:
    """An independent set of loop rows (indices into all rows of all cuts) at every sample.

    Raises:
        DescriptionError: No row set is independent at every sample.
    """
    full = list(data.equations.loop_terms(data.states(np.array(samples)), full=True)[1])
    ranks = [rank(k) for k in full]
    structural_rank = max(ranks)
    if structural_rank == 0:
        return np.zeros(0, dtype=int)
    pivots = pivoted_columns(full[int(np.argmax(ranks))].T)
    rows = np.sort(pivots[:structural_rank])
    for k in full:
        if rank(k[rows]) < structural_rank:
            raise DescriptionError("could not find loop rows independent at every sampled configuration",
                                   file=source)
    return rows


def velocity_joint_ids(model: pin.Model) -> np.ndarray:
    """The id of the joint of each velocity coordinate (nv,)."""
    ids = np.zeros(model.nv, dtype=int)
    for index in range(1, model.njoints):
        joint = model.joints[index]
        ids[joint.idx_v: joint.idx_v + joint.nv] = index
    return ids


def velocity_joint_names(model: pin.Model) -> list[str]:
    """The name of the joint of each velocity coordinate (nv,)."""
    return [model.names[int(index)] for index in velocity_joint_ids(model)]


def find_idle_freedoms(data: KinematicsData, joints: JointSets, q: np.ndarray, source: str) -> list[IdleFreedom]:
    """The idle freedoms at configuration ``q``: a basis of the motions that keep the loops closed with
    the actuators locked, each with the coordinate it holds.

    The held coordinates are those of the basis's best-conditioned square block (pivoted QR); the
    motions are the basis with that block made the identity.

    Raises:
        MobilityMismatch: A motion with the actuators locked moves the task coordinates (the
            actuators do not determine the task).
    """
    equations = data.equations
    states = data.states(q[None])
    locked = np.vstack([equations.loop_terms(states)[1][0], np.eye(equations.nv)[joints.actuated_v]])
    free = null_space(locked, rcond=1e-9)
    if free.shape[1] and rank(equations.task_terms(states)[1][0] @ free):
        raise MobilityMismatch(
            f"the actuators {', '.join(joints.actuated_names)} do not determine the task: with them locked, "
            "the closed chain still moves the task frame", file=source)
    if not free.shape[1]:
        return []
    held = np.sort(pivoted_columns(free.T)[:free.shape[1]])
    motions = free @ np.linalg.inv(free[held])
    names = velocity_joint_names(data.model)
    freedoms = []
    for k, column in enumerate(held):
        moving = np.abs(motions[:, k]) > 1e-9 * np.abs(motions[:, k]).max()
        freedoms.append(IdleFreedom(held=names[column], held_v=int(column),
                                    joints=tuple(dict.fromkeys(n for n, m in zip(names, moving) if m)),
                                    motion=motions[:, k]))
    return freedoms


def check_mobility(data: KinematicsData, joints: JointSets, task: TaskSpec, samples: list[np.ndarray],
                   idle: list[IdleFreedom], source: str) -> Mobility:
    """The mobility, checked against the actuators, the idle freedoms, the task and the redundant joints.

    Raises:
        MobilityMismatch: The actuators or the task do not match the closed chain's freedoms.
    """
    equations = data.equations
    nv, na, m = equations.nv, len(joints.actuated_names), len(task.coordinates)
    structural_rank = equations.loop_count
    dof = nv - structural_rank
    if dof != na + len(idle):
        raise MobilityMismatch(
            f"the closed chain has {dof} DOF (nv={nv}, loop rank={structural_rank}) but {na} "
            f"actuators ({', '.join(joints.actuated_names)}) and {len(idle)} idle freedoms: actuate exactly "
            f"{dof - len(idle)} joints", file=source)
    states = data.states(samples[0][None])
    loops = equations.loop_terms(states)[1][0]
    end_effector = rank(equations.task_terms(states)[1][0] @ null_space(loops))
    if end_effector != m:
        raise MobilityMismatch(
            f"the task {' '.join(task.coordinates)} of frame {task.frame!r} has {m} "
            f"coordinates but the closed chain moves that frame in {end_effector} directions",
            file=source, element="<redres><task>")
    redundancy = na - m
    if len(joints.redundant_names) != redundancy:
        raise MobilityMismatch(
            f"the degree of redundancy is {redundancy} ({na} actuators, {m} task coordinates; the closed chain "
            f"has {dof} DOF with {len(idle)} idle freedoms) but "
            f"{len(joints.redundant_names)} redundant joints are declared: list {redundancy} actuated "
            "joints in <redres><redundant joints=...>", file=source)
    unknown_v = np.setdiff1d(np.arange(nv), np.concatenate([joints.redundant_v, [f.held_v for f in idle]]))
    for q in samples:
        if rank(equations.system(data.states(q[None]))[1][0][:, unknown_v]) < len(unknown_v):
            raise MobilityMismatch(
                f"the redundant joints {', '.join(joints.redundant_names)} with the task do not determine "
                "the configuration: choose other redundant joints", file=source)
    return Mobility(mechanism=dof, end_effector=end_effector, actuators=na, redundancy=redundancy, idle=len(idle))


def velocity_layout(data: KinematicsData, joints: JointSets, idle: list[IdleFreedom],
                    samples: list[np.ndarray]) -> VelocityLayout:
    """The index sets of the kinematics; detects task coordinates that are tree joints (the task
    Jacobian one signed selector at every sample configuration, home first)."""
    nv = data.equations.nv
    held_v = np.array([f.held_v for f in idle], dtype=int)
    unknown_v = np.setdiff1d(np.arange(nv), np.concatenate([joints.redundant_v, held_v]))
    passive_v = np.setdiff1d(np.arange(nv), np.concatenate([joints.actuated_v, held_v]))
    tasks = data.equations.task_terms(data.states(np.array(samples)))[1]
    task = tasks[0]
    columns = np.abs(task).argmax(axis=1)
    selector = np.zeros_like(task)
    selector[np.arange(len(columns)), columns] = np.sign(task[np.arange(len(columns)), columns])
    direct = (np.allclose(tasks, selector, atol=1e-12) and len(set(columns)) == len(columns)
              and not np.isin(columns, joints.actuated_v).any())
    redundant = np.array([joints.actuated_names.index(n) for n in joints.redundant_names], dtype=int)
    others = np.setdiff1d(np.arange(len(joints.actuated_names)), redundant)
    return VelocityLayout(
        unknown_v=unknown_v, passive_v=passive_v, held_v=held_v, task_columns=columns if direct else None,
        task_signs=selector[np.arange(len(columns)), columns] if direct else None,
        task_joint_names=list(dict.fromkeys(velocity_joint_names(data.model)[c] for c in columns)) if direct else [],
        elimination_v=np.setdiff1d(passive_v, columns) if direct else passive_v,
        other_actuators=others, redundant_actuators=redundant,
        other_rows=np.searchsorted(unknown_v, joints.actuated_v[others]))
