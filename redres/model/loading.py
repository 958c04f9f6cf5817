"""Finding and loading robots: bundled ones by name, any URDF/xacro by path."""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path

from ..exceptions import DescriptionError
from .arm_sidecar import ARM_SIDECAR, read_arm_sidecar
from .description import read_description
from .robot_model import RobotModel
from .variants import check_arguments, match_variant

_ROBOT_SUFFIXES = (ARM_SIDECAR, ".urdf.xacro", ".xacro", ".urdf")


def robots_directory() -> Path:
    """The folder of bundled robots (``REDRES_ROBOTS`` overrides it)."""
    override = os.environ.get("REDRES_ROBOTS")
    if override:
        return Path(override)
    return Path(str(resources.files("redres") / "robots"))


def _description_file(folder: Path) -> Path | None:
    for suffix in _ROBOT_SUFFIXES:
        candidates = sorted(folder.glob(f"*{suffix}"))
        if candidates:
            return candidates[0]
    return None


def bundled_robots() -> dict[str, Path]:
    """Bundled robot names (folder names under ``robots/``) -> description file, sorted."""
    root = robots_directory()
    found = {}
    if root.is_dir():
        for folder in sorted(p for p in root.iterdir() if p.is_dir()):
            path = _description_file(folder)
            if path is not None:
                found[folder.name] = path
    return found


def resolve(name_or_path: str | os.PathLike) -> Path:
    """The description file of a bundled robot name or a path.

    Raises:
        DescriptionError: Neither a bundled robot nor an existing file.
    """
    robots = bundled_robots()
    key = str(name_or_path)
    if key in robots:
        return robots[key]
    path = Path(name_or_path)
    if path.is_dir():
        found = _description_file(path)
        if found is not None:
            return found
    if path.is_file():
        return path
    raise DescriptionError(
        f"{key!r} is neither a bundled robot ({', '.join(robots) or 'none found'}) nor a URDF/xacro file")


def load(name_or_path: str | os.PathLike, trust_xacro: bool = False, task_frame: str | None = None,
         task_coordinates: list[str] | None = None, fixed_joints: list[str] | None = None,
         **xacro_args: str) -> RobotModel:
    """Load a closed-chain robot.

    Args:
        name_or_path: A bundled robot name (``"3prrr"``) or a URDF/xacro file (or its folder).
        trust_xacro: Expand a xacro file that is not bundled: this runs its Python (docs/security.md).
        task_frame, task_coordinates: The task where the description names none (e.g. Gepetto's robots).
        fixed_joints: Joints to freeze at 0 and no longer actuate (as Gepetto's FIXED), e.g. one
            leg of a biped to plan the other foot.
        **xacro_args: Xacro arguments, e.g. ``variant="3PRRR"``; a variant is matched to the
            declared ones regardless of case, and the default is passed when none is given
            (so ``RobotModel.variant`` names the variant used).

    Returns:
        The analysed :class:`RobotModel`.

    Raises:
        DescriptionError: (or a subclass) for a missing or invalid description.

    Example:
        >>> robot = redres.load("3prrr", variant="2PRRR+RRR")
    """
    path = resolve(name_or_path)
    if path.name == ARM_SIDECAR:
        if xacro_args:
            raise DescriptionError(f"xacro arguments {sorted(xacro_args)} given for a serial arm", file=str(path))
        return RobotModel(read_arm_sidecar(path))
    check_arguments(path, xacro_args)
    variant = match_variant(path, xacro_args.pop("variant", None))
    if variant is not None:
        xacro_args["variant"] = variant
    trusted = trust_xacro or robots_directory().resolve() in path.resolve().parents
    return RobotModel(read_description(path, trust_xacro=trusted, task_frame=task_frame,
                                       task_coordinates=task_coordinates, fixed_joints=fixed_joints, **xacro_args))
