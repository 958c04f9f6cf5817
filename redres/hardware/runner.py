"""Running a plan file on drives: from the plan to a trajectory, the pre-flight check, the
backend's life cycle, and the run log (written whatever the outcome)."""

from __future__ import annotations

import dataclasses
import itertools
import os
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..exceptions import DriveFault, HardwareError, RedresError
from .extras import import_epos2_module
from .hardware_file import bundled_hardware, load_hardware
from .interface import open_backend
from .preflight import axis_limits, check_trajectory
from .run_log import RunLog
from .trajectory import trajectory_from_plan

_CHANNELS = itertools.count()


@dataclass
class RunReport:
    """What a completed run did.

    Attributes:
        final: Measured joint positions at the end [rad or m], (actuators,).
        planned: The plan's last point [rad or m], (actuators,).
        log: The log file written, if one was asked for.
        samples: Rows in the log.
    """

    final: np.ndarray
    planned: np.ndarray
    log: Path | None
    samples: int


def run_plan(plan, robot, backend: str = "sim", hardware: str | os.PathLike | None = None,
             simulated_drives=False, faults=(), log: str | os.PathLike | None = None, progress=None) -> RunReport:
    """Run ``plan`` on drives and return what was measured.

    Args:
        plan: A :class:`redres.Plan`.
        robot: The :class:`redres.RobotModel` it was planned for.
        backend: A registered backend name (``sim``, ``epos2``).
        hardware: The hardware file (default: the robot's bundled one, if any).
        simulated_drives: Serve the ``epos2`` backend with simulated drives on a
            ``virtual`` bus: ``True`` for new ones (starting at the plan's first point),
            or a :class:`~redres.hardware.simulated_drive.SimulatedDrives` of the caller's.
        faults: (fault, seconds, actuator or None) to inject into the simulated drives.
        log: The run log to write (``.npz``), also when the run stops early.
        progress: ``progress(stage, done, total)``, as the command line's progress bar.

    Raises:
        NotWithinLimits: The pre-flight check refused the plan (nothing was sent).
        ConfigError: A bad hardware file.
        HardwareError: The bus or a drive cannot be reached or configured.
        DriveFault: A drive faulted during the run (every axis halted; the log is written).
    """
    if list(plan.actuated_names) != list(robot.actuated_names):
        raise HardwareError(f"the plan drives {plan.actuated_names}, the robot has actuators {robot.actuated_names}")
    hardware_path = hardware if hardware is not None else bundled_hardware(robot.name)
    config = None if hardware_path is None else load_hardware(hardware_path, robot)
    if backend == "epos2" and config is None:
        raise HardwareError(f"robot {robot.name!r} has no bundled hardware file: give one (--hardware)")
    if (faults or simulated_drives) and backend != "epos2":
        raise HardwareError("simulated drives and injected faults are EPOS2 drives: use --backend epos2")
    if faults and simulated_drives is False:
        raise HardwareError("faults are injected into simulated drives: add --simulated-drives")
    limits = axis_limits(robot, config)
    period = config.record_period_ms / 1e3 if config is not None else float(plan.meta.get("dt", 0.01))
    trajectory = trajectory_from_plan(plan, period)
    check_trajectory(trajectory, limits, config if backend == "epos2" else None)

    records = RunLog(trajectory.names)
    meta = {"backend": backend, "hardware": None if hardware_path is None else str(hardware_path),
            "simulated_drives": bool(simulated_drives), "faults": [list(f) for f in faults],
            "plan_robot": plan.meta.get("robot"), "plan_variant": plan.meta.get("variant"), "outcome": "interrupted",
            "fault": None}

    def record(t: float, measured: np.ndarray) -> None:
        records.add(t, trajectory.sample([t])[0][0], measured)
        if progress is not None:
            progress("running", int(1000 * min(t, trajectory.duration)), int(1000 * trajectory.duration))

    try:
        with ExitStack() as stack:
            if simulated_drives is not False and config is not None:  # (epos2 has a hardware file)
                simulation = simulated_drives
                if simulation is True:
                    channel = f"redres-{os.getpid()}-{next(_CHANNELS)}"
                    simulation = import_epos2_module("simulated_drive").SimulatedDrives(
                        config, channel, start=trajectory.position[0])
                config = dataclasses.replace(config, interface="virtual", channel=simulation.channel)
                for fault, seconds, actuator in faults:
                    simulation.inject(fault, seconds, actuator)
                stack.enter_context(simulation)
            drives = stack.enter_context(open_backend(backend, trajectory.names, hardware=config))
            drives.configure(limits)
            drives.enable()
            drives.move_to(trajectory.position[0])
            drives.execute(trajectory, on_sample=record)
            final = drives.positions()
        meta["outcome"] = "completed"
    except DriveFault as error:
        meta["outcome"], meta["fault"] = "fault", str(error)
        raise
    except RedresError as error:
        meta["outcome"], meta["fault"] = "error", str(error)
        raise
    finally:
        if log is not None:
            records.save(log, meta)
    return RunReport(final=final, planned=np.array(plan.actuated[-1]), log=None if log is None else Path(log),
                     samples=len(records))
