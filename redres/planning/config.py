"""Planning configuration: costs and weights, smoothing weights, limits, from TOML.

Example (SI units throughout)::

    imports = ["my_lab.costs"]  # modules that register costs of their own (optional)

    [costs]                     # registered cost name = weight c_k (eq. 23)
    jacobian_isotropy = 0.75
    link_distance = 75.0
    stroke_barrier = 0.025e-9

    [smoothing]                 # eqs. 3-4, Table 2
    method = "ddp"              # or "banded" (exact whole-horizon solve) or "qp" (proxsuite, slow)
    cr = 2000.0
    ca = 0.1
    cfv = 300.0
    cfa = 1e16

    [limits]                    # per redundant joint: a number or a list
    jerk = 60.0                 # [m/s^3]
    acceleration = 1.5          # [m/s^2]
    velocity = 0.2              # [m/s]; default: the joints' URDF velocity limit

    [gradient_projection]
    tolerance = 1e-9            # [m] largest BDF residual left per step (Newton's stop)
    accuracy = 1e-6             # [m] largest estimated local error per integration step

    [redundancy]
    parametrisation = "joints"  # or "null_space": eq. 2's general form (serial arms, docs/arms.md)
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._toml import read_toml
from ..costs import PAPER_WEIGHTS
from ..exceptions import ConfigError
from ..formats import CONFIG_SECTIONS, PARAMETRISATIONS, first_unknown, unknown_key_message
from ..validate import number, number_or_list

SMOOTHING_KEYS = tuple(k for k in CONFIG_SECTIONS["smoothing"] or () if k != "method")
LIMIT_KEYS = CONFIG_SECTIONS["limits"] or ()
METHODS = ("ddp", "banded", "qp")


@dataclass
class PlanningConfig:
    """Everything :func:`redres.plan` can be told.

    Attributes:
        costs: Cost weights by registered name.
        cost_options: Options per cost name.
        smoothing: Smoothing weights cr, ca, cfv, cfa (missing keys: Table 2).
        method: "ddp", "banded" or "qp" (see :func:`redres.smoothing.smooth`).
        limits: jerk, acceleration, velocity limits, each > 0 (None: unlimited; velocity None: from URDF).
        tolerance: Gradient-projection residual tolerance [m or rad].
        accuracy: Gradient-projection local error per step [m or rad].
        parametrisation: "joints" (the redundant joints are zeta) or "null_space" (eq. 2, serial arms).
        source: File it came from.
    """

    costs: dict[str, float] = field(default_factory=lambda: dict(PAPER_WEIGHTS))
    cost_options: dict[str, dict] = field(default_factory=dict)
    smoothing: dict[str, float] = field(default_factory=dict)
    method: str = "ddp"
    limits: dict[str, object] = field(default_factory=dict)
    tolerance: float = 1e-9
    accuracy: float = 1e-6
    parametrisation: str = "joints"
    source: str | None = None

    def limit(self, key: str, joints: list[str]) -> np.ndarray | None:
        """The limit ``key`` (jerk, acceleration, velocity) per joint of ``joints``, or None if unset.

        Raises:
            ConfigError: A list whose length is not the number of joints (naming them).
        """
        value = self.limits.get(key)
        if value is None:
            return None
        array = np.asarray(value, dtype=float)
        if array.ndim == 1 and len(array) != len(joints):
            raise ConfigError(f"{self.source or 'config'}: [limits] {key}: expected one number or a list of "
                              f"{len(joints)} ({', '.join(joints)}), found a list of {len(array)}")
        return np.broadcast_to(array, (len(joints),)).copy()


def _table(data: dict, key: str, source: str) -> dict:
    value = data.get(key, {})
    if not isinstance(value, dict):
        raise ConfigError(f"{source}: {key}: expected a table [{key}], found {type(value).__name__} {value!r:.60}")
    return value


def _known(table: dict, section: str, source: str) -> None:
    known = CONFIG_SECTIONS[section] or ()
    unknown = first_unknown(table, known)
    if unknown is not None:
        raise ConfigError(f"{source}: [{section}] {unknown_key_message(unknown, known)}")


def load_config(path: str | Path) -> PlanningConfig:
    """Read a planning configuration from TOML.

    Raises:
        ConfigError: Unreadable file, unknown section or key (naming the nearest known one),
            values of the wrong type or range (names file and key).
    """
    source = str(path)
    data = read_toml(path, "config")
    unknown = first_unknown(data, CONFIG_SECTIONS)
    if unknown is not None:
        raise ConfigError(f"{source}: {unknown_key_message(unknown, CONFIG_SECTIONS, 'section')}")
    config = PlanningConfig(source=source)
    imports = data.get("imports", [])
    if not isinstance(imports, list) or not all(isinstance(m, str) for m in imports):
        raise ConfigError(f"{source}: imports: expected a list of module names, found {imports!r:.60}")
    for module in imports:
        try:
            importlib.import_module(module)
        except ImportError as error:
            raise ConfigError(f"{source}: imports: cannot import {module!r} ({error})") from None
    if "costs" in data:
        config.costs = {name: number(w, f"{source}: [costs] {name}", ConfigError, non_negative=True)
                        for name, w in _table(data, "costs", source).items()}
    for name, options in _table(data, "cost_options", source).items():
        if not isinstance(options, dict):
            raise ConfigError(f"{source}: [cost_options] {name}: expected a table of options "
                              f"([cost_options.{name}]), found {options!r:.60}")
        config.cost_options[name] = dict(options)
    smoothing = dict(_table(data, "smoothing", source))
    _known(smoothing, "smoothing", source)
    config.method = smoothing.pop("method", "ddp")
    if config.method not in METHODS:
        raise ConfigError(f"{source}: [smoothing] method: expected one of {', '.join(METHODS)}, "
                          f"found {config.method!r:.60}")
    for key, value in smoothing.items():
        config.smoothing[key] = number(value, f"{source}: [smoothing] {key}", ConfigError, non_negative=True)
    limits = _table(data, "limits", source)
    _known(limits, "limits", source)
    for key, value in limits.items():
        config.limits[key] = number_or_list(value, f"{source}: [limits] {key}", ConfigError, positive=True)
    projection = _table(data, "gradient_projection", source)
    _known(projection, "gradient_projection", source)
    for key, value in projection.items():
        setattr(config, key, number(value, f"{source}: [gradient_projection] {key}", ConfigError, positive=True))
    redundancy = _table(data, "redundancy", source)
    _known(redundancy, "redundancy", source)
    config.parametrisation = redundancy.get("parametrisation", "joints")
    if config.parametrisation not in PARAMETRISATIONS:
        raise ConfigError(f"{source}: [redundancy] parametrisation: expected one of {', '.join(PARAMETRISATIONS)}, "
                          f"found {config.parametrisation!r:.60}")
    return config
