"""The known keys of every file format redres reads, in one place.

Each loader checks its file against the schema here, and the format reference of the
docs is tested against it: a key added to a format is added here first. An unknown key
is an error that names the nearest known one (a typo such as ``duration`` beside
``durations`` must not pass silently).
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable

TASK_TOML_KEYS = ("name", "coordinates", "poses", "durations", "dt", "profile")
"""Top-level keys of a TOML task file."""

CSV_TASK_TIME_COLUMN = "t"
"""First header field of a CSV task file; the task coordinates follow it."""

CONFIG_SECTIONS: dict[str, tuple[str, ...] | None] = {
    "imports": None,              # a list of module names
    "costs": None,                # registered cost name = weight (the registry holds the names)
    "cost_options": None,         # registered cost name = table of that cost's options
    "smoothing": ("method", "cr", "ca", "cfv", "cfa"),
    "limits": ("jerk", "acceleration", "velocity"),
    "gradient_projection": ("tolerance", "accuracy"),
    "redundancy": ("parametrisation",),
}
"""Sections of a planning config TOML and, where fixed, the keys of each."""

PARAMETRISATIONS = ("joints", "null_space")
"""Values of ``[redundancy] parametrisation``: the paper's joint-parametrised form, or eq. 2's
null-space form (serial arms, docs/arms.md)."""

ROBOT_YAML_KEYS = ("closed_loop", "type", "name_mot", "joint_name", "joint_type",
                   "task_frame", "task_coordinates", "redundant", "home")
"""Keys of a Gepetto ``robot.yaml`` sidecar: Gepetto's own five, then redres's four."""

GEPETTO_LOOP_TYPES = ("3d", "6d")
"""Values of ``type`` in ``robot.yaml``, read without regard to case (``6D`` = ``6d``)."""

GEPETTO_JOINT_TYPES = ("SPHERICAL", "FIXED", "UJOINT_XY", "UJOINT_XZ", "UJOINT_YX", "UJOINT_YZ",
                       "UJOINT_ZX", "UJOINT_ZY")
"""Values of ``joint_type`` in ``robot.yaml``: the joint of the same place in ``joint_name``
becomes a spherical joint, is frozen at 0, or becomes two revolute joints (axes in order)."""

REDRES_ELEMENTS = ("task", "redundant", "locked", "home", "distance", "variants", "default_task")
"""Children of the ``<redres>`` element of a URDF."""

PLAN_META_REQUIRED = ("format", "format_version")
"""Keys every plan file's ``meta`` holds (the arrays are the fields of :class:`redres.Plan`)."""


def nearest(key: str, known: Iterable[str]) -> str | None:
    """The known key nearest to ``key`` (difflib's ratio of at least 0.6), or None."""
    matches = difflib.get_close_matches(key, list(known), n=1)
    return matches[0] if matches else None


def unknown_key_message(key: str, known: Iterable[str], kind: str = "key") -> str:
    """``unknown key 'x'; did you mean 'y'? (known: ...)`` for an error message."""
    known = list(known)
    guess = nearest(key, known)
    hint = f"; did you mean {guess!r}?" if guess else ""
    return f"unknown {kind} {key!r}{hint} (known: {', '.join(known)})"


def first_unknown(found: Iterable[str], known: Iterable[str]) -> str | None:
    """The first key of ``found`` that is not in ``known``, or None."""
    known = set(known)
    return next((key for key in found if key not in known), None)
