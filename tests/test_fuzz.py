"""Fuzzing the loaders: generated malformed tasks, configs, descriptions and plan files give
either a result or one of redres's own exceptions, never another exception, each case within
a bounded time (hypothesis's deadline)."""

from __future__ import annotations

import io
import math
import random
import shutil
import tempfile
from datetime import timedelta
from pathlib import Path

import numpy as np
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_validation_plan import make_plan

import redres
from redres.exceptions import RedresError
from redres.formats import CONFIG_SECTIONS, ROBOT_YAML_KEYS, TASK_TOML_KEYS
from redres.model.description import parse_urdf, read_description
from redres.model.loading import bundled_robots
from redres.planning.config import load_config
from redres.planning.plan_file import Plan
from redres.tasks import load_task

FUZZ = settings(max_examples=40, deadline=timedelta(seconds=10), derandomize=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
"""Each case must end within 10 s (a hang fails the test); derandomized so CI is repeatable."""

_WORK = Path(tempfile.mkdtemp(prefix="redres-fuzz-"))

scalars = st.one_of(st.integers(-10**6, 10**6), st.floats(allow_nan=True, allow_infinity=True), st.booleans(),
                    st.text(max_size=8), st.sampled_from([0.002, 1.0, 0.0, -1.0, 1e-12, 1e300]))
values = st.recursive(scalars, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                       st.dictionaries(st.text(min_size=1, max_size=6), inner,
                                                                       max_size=3)), max_leaves=12)


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf") if math.isinf(value) else repr(value)
    if isinstance(value, int):
        return repr(value)
    if isinstance(value, str):
        return _toml_string(value)
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return "{" + ", ".join(f"{_toml_string(k)} = {_toml_value(v)}" for k, v in value.items()) + "}"


def _toml_string(text: str) -> str:
    return '"' + "".join(c if c.isprintable() and c not in '"\\' else f"\\u{ord(c):04x}" if ord(c) < 0x10000
                         else f"\\U{ord(c):08x}" for c in text) + '"'


def toml_text(data: dict) -> str:
    """A TOML text of ``data`` (top-level keys as ``key = value``)."""
    return "".join(f"{_toml_string(key)} = {_toml_value(value)}\n" for key, value in data.items())


def _refused_or_read(call) -> None:
    try:
        call()
    except RedresError as error:
        assert str(error)  # a message, never an empty one


def _mutate(data: bytes, seed: int, edits: int) -> bytes:
    """``data`` with ``edits`` random byte changes, cuts or insertions."""
    generator = random.Random(seed)
    data = bytearray(data)
    for _ in range(edits):
        kind, at = generator.randrange(3), generator.randrange(max(len(data), 1))
        if kind == 0 and data:
            data[at] = generator.randrange(256)
        elif kind == 1:
            del data[at:at + generator.randrange(1, 64)]
        else:
            data[at:at] = bytes(generator.randrange(256) for _ in range(generator.randrange(1, 8)))
    return bytes(data)


task_tables = st.fixed_dictionaries({}, optional={
    **{key: values for key in TASK_TOML_KEYS},
    "coordinates": st.one_of(values, st.just(["x", "y"])), "dt": st.one_of(values, st.floats(1e-4, 1.0)),
    "poses": st.one_of(values, st.lists(st.lists(st.floats(-1, 1), min_size=2, max_size=2), min_size=2, max_size=4)),
    "durations": st.one_of(values, st.lists(st.floats(1e-3, 2.0), min_size=1, max_size=3)),
    "duration": values})


@FUZZ
@given(task_tables)
def test_tasks(data):
    path = _WORK / "task.toml"
    path.write_text(toml_text(data))
    _refused_or_read(lambda: load_task(path))


@FUZZ
@given(st.binary(max_size=300), st.sampled_from(["task.toml", "task.csv", "config.toml"]))
def test_bytes_as_tasks_and_configs(data, name):
    path = _WORK / name
    path.write_bytes(data)
    _refused_or_read(lambda: load_config(path) if name == "config.toml" else load_task(path))


@FUZZ
@given(st.lists(st.lists(st.one_of(st.floats(allow_nan=True), st.text(max_size=4)), max_size=4), max_size=6),
       st.lists(st.text(max_size=3), max_size=4))
def test_csv_tasks(rows, header):
    path = _WORK / "task.csv"
    path.write_text("\n".join(",".join(map(str, row)) for row in [["t", *header], *rows]))
    _refused_or_read(lambda: load_task(path))


config_tables = st.fixed_dictionaries({}, optional={
    **{section: st.one_of(values, st.dictionaries(st.sampled_from(keys or ("jacobian_isotropy", "link_distance",
                                                                           "nope")), values, max_size=4))
       for section, keys in CONFIG_SECTIONS.items() if section != "imports"},
    "imports": st.one_of(values, st.lists(st.sampled_from(["math", "no_such_module_xyz", ""]), max_size=2)),
    "limit": values})


@FUZZ
@given(config_tables)
def test_configs(data):
    path = _WORK / "config.toml"
    path.write_text(toml_text({k: v for k, v in data.items() if not isinstance(v, dict)})
                    + "".join(f"[{_toml_string(section)}]\n" + toml_text(table) for section, table in data.items()
                              if isinstance(table, dict)))
    _refused_or_read(lambda: load_config(path))


yaml_tables = st.fixed_dictionaries({}, optional={
    **{key: values for key in ROBOT_YAML_KEYS},
    "closed_loop": st.one_of(values, st.just([["closedloop_A", "closedloop_B"]])),
    "type": st.one_of(values, st.lists(st.sampled_from(["3d", "6D", "4d"]), max_size=2)),
    "name_mot": st.one_of(values, st.just(["mot1", "mot2"])),
    "joint_name": st.one_of(values, st.lists(st.sampled_from(["elbow1", "elbow2", "mot1", "nope"]), max_size=2)),
    "joint_type": st.one_of(values, st.lists(st.sampled_from(["SPHERICAL", "FIXED", "UJOINT_XY", "UJOINT_XX"]),
                                             max_size=2)),
    "home": st.one_of(values, st.dictionaries(st.sampled_from(["mot1", "elbow1", "x"]), values, max_size=2))})


@FUZZ
@given(yaml_tables)
def test_robot_yaml(data):
    folder = _WORK / "gepetto"
    if not folder.exists():
        shutil.copytree(bundled_robots()["five_bar"].parent, folder)
    (folder / "robot.yaml").write_text(yaml.safe_dump(data))
    _refused_or_read(lambda: read_description(folder / "five_bar.urdf"))


@settings(FUZZ, max_examples=15)
@given(yaml_tables)
def test_robot_yaml_loaded_as_robots(data):
    folder = _WORK / "gepetto_loaded"
    if not folder.exists():
        shutil.copytree(bundled_robots()["five_bar"].parent, folder)
    (folder / "robot.yaml").write_text(yaml.safe_dump({"task_frame": "effector", "task_coordinates": ["x", "y"],
                                                       **data}))
    _refused_or_read(lambda: redres.load(folder / "five_bar.urdf"))


URDF = bundled_robots()["five_bar"].read_bytes()


@FUZZ
@given(st.integers(0, 2**32), st.integers(1, 12))
def test_urdf_text(seed, edits):
    text = _mutate(URDF, seed, edits)
    path = _WORK / "mutated.urdf"
    path.write_bytes(text)
    _refused_or_read(lambda: read_description(path))


@settings(FUZZ, max_examples=15)
@given(st.integers(0, 2**32), st.integers(1, 4))
def test_urdf_loaded_as_robots(seed, edits):
    folder = _WORK / "mutated_robot"
    if not folder.exists():
        shutil.copytree(bundled_robots()["five_bar"].parent, folder)
    (folder / "five_bar.urdf").write_bytes(_mutate(URDF, seed, edits))
    _refused_or_read(lambda: redres.load(folder / "five_bar.urdf"))


@FUZZ
@given(st.sampled_from(['<limit lower="{}" upper="{}" effort="1" velocity="{}"/>',
                        '<origin xyz="{} {} {}" rpy="0 0 0"/>', '<axis xyz="{} {} {}"/>']),
       st.lists(st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr), st.text(max_size=3)),
                min_size=3, max_size=3))
def test_urdf_values(template, numbers):
    text = URDF.decode().replace('<limit lower="-6.283185307179586" upper="6.283185307179586" effort="1.0" '
                                 'velocity="10.0"/>', template.format(*numbers).replace("&", "&amp;")
                                 .replace("<limit lower=\"<", "<limit lower=\"&lt;"), 1)
    _refused_or_read(lambda: parse_urdf(text))


PLAN = io.BytesIO()
np.savez(PLAN, **{name: getattr(make_plan(), name) for name in ("t", "pose", "zeta_ref", "zeta", "zeta_vel",
                                                                 "zeta_acc", "jerk", "actuated", "q", "type2",
                                                                 "det_a")},
         actuated_names=np.array(["m0", "m1", "m2"]), q_names=np.array([f"j{i}" for i in range(5)]),
         meta=np.array('{"format": "redres-plan", "format_version": 2}'))


@FUZZ
@given(st.integers(0, 2**32), st.integers(1, 16))
def test_plan_files(seed, edits):
    path = _WORK / "plan.npz"
    path.write_bytes(_mutate(PLAN.getvalue(), seed, edits))
    _refused_or_read(lambda: Plan.load(path))


@FUZZ
@given(st.dictionaries(st.sampled_from(["t", "pose", "zeta", "jerk", "q", "meta", "actuated_names", "type2"]),
                       st.one_of(st.lists(st.floats(allow_nan=True), max_size=5).map(np.array),
                                 st.lists(st.text(max_size=3), max_size=3).map(np.array),
                                 st.text(max_size=20).map(np.array)), max_size=8))
def test_plan_arrays(arrays):
    path = _WORK / "arrays.npz"
    contents = dict(np.load(io.BytesIO(PLAN.getvalue())))
    contents.update(arrays)
    np.savez(path, **contents)
    _refused_or_read(lambda: Plan.load(path))
