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
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._toml import read_toml
from ..costs import PAPER_WEIGHTS
from ..exceptions import ConfigError

SMOOTHING_KEYS = ("cr", "ca", "cfv", "cfa")
LIMIT_KEYS = ("jerk", "acceleration", "velocity")


@dataclass
class PlanningConfig:
    """Everything :func:`redres.plan` can be told.

    Attributes:
        costs: Cost weights by registered name.
        cost_options: Options per cost name.
        smoothing: Smoothing weights cr, ca, cfv, cfa (missing keys: Table 2).
        method: "ddp", "banded" or "qp" (see :func:`redres.smoothing.smooth`).
        limits: jerk, acceleration, velocity limits (None: unlimited; velocity None: from URDF).
        tolerance: Gradient-projection residual tolerance [m or rad].
        accuracy: Gradient-projection local error per step [m or rad].
        source: File it came from.
    """

    costs: dict[str, float] = field(default_factory=lambda: dict(PAPER_WEIGHTS))
    cost_options: dict[str, dict] = field(default_factory=dict)
    smoothing: dict[str, float] = field(default_factory=dict)
    method: str = "ddp"
    limits: dict[str, object] = field(default_factory=dict)
    tolerance: float = 1e-9
    accuracy: float = 1e-6
    source: str | None = None


def _number(value, where: str, allow_list: bool = False):
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"{where} must be a number, got {value!r}") from None
    if array.ndim > (1 if allow_list else 0) or not np.all(np.isfinite(array)) or np.any(array < 0):
        raise ConfigError(f"{where} must be a finite number >= 0{' (or a list of them)' if allow_list else ''}, "
                          f"got {value!r}")
    return array.tolist()


def load_config(path: str | Path) -> PlanningConfig:
    """Read a planning configuration from TOML.

    Raises:
        ConfigError: Unreadable file, unknown section or key, bad numbers (names file and key).
    """
    source = str(path)
    data = read_toml(path, "config")
    known = {"imports", "costs", "cost_options", "smoothing", "limits", "gradient_projection"}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ConfigError(f"{source}: unknown sections {unknown}; known: {sorted(known)}")
    config = PlanningConfig(source=source)
    for module in data.get("imports", []):
        try:
            importlib.import_module(str(module))
        except ImportError as error:
            raise ConfigError(f"{source}: imports: cannot import {module!r} ({error})") from None
    if "costs" in data:
        config.costs = {name: _number(w, f"{source}: [costs] {name}") for name, w in data["costs"].items()}
    config.cost_options = dict(data.get("cost_options", {}))
    smoothing = dict(data.get("smoothing", {}))
    config.method = str(smoothing.pop("method", "ddp"))
    if config.method not in ("ddp", "banded", "qp"):
        raise ConfigError(f"{source}: [smoothing] method must be 'ddp', 'banded' or 'qp', got {config.method!r}")
    for key, value in smoothing.items():
        if key not in SMOOTHING_KEYS:
            raise ConfigError(f"{source}: [smoothing] unknown key {key!r}; known: {list(SMOOTHING_KEYS)}")
        config.smoothing[key] = _number(value, f"{source}: [smoothing] {key}")
    for key, value in data.get("limits", {}).items():
        if key not in LIMIT_KEYS:
            raise ConfigError(f"{source}: [limits] unknown key {key!r}; known: {list(LIMIT_KEYS)}")
        config.limits[key] = _number(value, f"{source}: [limits] {key}", allow_list=True)
    projection = data.get("gradient_projection", {})
    for key, value in projection.items():
        if key not in ("tolerance", "accuracy"):
            raise ConfigError(f"{source}: [gradient_projection] unknown key {key!r}; known: ['tolerance', 'accuracy']")
        number = float(_number(value, f"{source}: [gradient_projection] {key}"))
        if not number > 0:
            raise ConfigError(f"{source}: [gradient_projection] {key} must be > 0")
        setattr(config, key, number)
    return config
