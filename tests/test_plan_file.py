"""Plan files name the columns of q, give every array's unit, hold no absolute path, and
record the variant used."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from lxml import etree

import redres
from redres.exceptions import PlanFileError
from redres.planning.plan_file import Plan, configuration_columns

SHORT_TASK = Path(__file__).parent / "data" / "short_task.toml"


@pytest.fixture(scope="module")
def short_plan() -> Plan:
    return redres.plan(redres.load("3prrr"), SHORT_TASK)


def _urdf_joint_types(robot) -> dict[str, str]:
    """Joint name -> URDF type, read from the expanded description's XML."""
    root = etree.fromstring(robot.description.urdf.encode())
    return {joint.get("name"): joint.get("type") for joint in root.findall("joint")}


def _strings(value):
    if isinstance(value, str):
        yield value
    elif isinstance(value, dict):
        for item in value.values():
            yield from _strings(item)
    elif isinstance(value, list):
        for item in value:
            yield from _strings(item)


def test_q_names_name_the_columns_of_q(short_plan, tmp_path):
    loaded = Plan.load(short_plan.save(tmp_path / "plan.npz"))
    assert len(loaded.q_names) == loaded.q.shape[1] == 12
    for column, name in enumerate(loaded.actuated_names):  # the actuated columns, found by name
        np.testing.assert_array_equal(loaded.q[:, loaded.q_names.index(name)], loaded.actuated[:, column])
    for column, name in enumerate(["x", "y", "alpha"]):  # the platform's tree joints are the pose
        np.testing.assert_allclose(loaded.q[:, loaded.q_names.index(name)], loaded.pose[:, column], atol=1e-9)


def test_every_array_has_its_unit(short_plan, tmp_path):
    loaded = Plan.load(short_plan.save(tmp_path / "plan.npz"))
    units = loaded.meta["units"]
    arrays = {"t", "pose", "zeta_ref", "zeta", "zeta_vel", "zeta_acc", "jerk", "actuated", "q", "type2", "det_a"}
    assert arrays <= set(units)
    for name in arrays:  # a unit per column, or one for a 1-D array
        array = getattr(loaded, name)
        assert isinstance(units[name], str) if array.ndim == 1 else len(units[name]) == array.shape[1], name
    types = _urdf_joint_types(redres.load("3prrr"))
    expected = {"prismatic": "m", "revolute": "rad", "continuous": "rad"}
    assert units["actuated"] == [expected[types[name]] for name in loaded.actuated_names]
    assert units["q"] == [expected[types[name]] for name in loaded.q_names]
    assert units["zeta"] == ["m"] * 3 and units["jerk"] == ["m/s^3"] * 3 and units["zeta_acc"] == ["m/s^2"] * 3
    assert units["pose"] == ["m", "m", "rad"] and units["t"] == "s"
    assert units["limits"]["velocity"] == ["m/s"] * 3


def test_continuous_and_multi_coordinate_joints_are_named_per_column():
    model = pin.Model()
    slide = model.addJoint(0, pin.JointModelPX(), pin.SE3.Identity(), "slide")
    wheel = model.addJoint(slide, pin.JointModelRUBZ(), pin.SE3.Identity(), "wheel")
    model.addJoint(wheel, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    names, units = configuration_columns(model)
    assert len(names) == model.nq == 7
    assert names == ["slide", "wheel.cos", "wheel.sin", "ball.0", "ball.1", "ball.2", "ball.3"]
    assert units == ["m", "1", "1", "1", "1", "1", "1"]


def test_no_absolute_path_in_the_meta(short_plan, tmp_path):
    loaded = Plan.load(short_plan.save(tmp_path / "plan.npz"))
    assert os.path.isabs(short_plan.meta["task_source"])  # in memory: where it came from
    assert loaded.meta["task_source"] == "short_task.toml"  # not beneath the plan's folder: its name
    assert loaded.meta["config_source"] == "plan.toml"  # the bundled robot's
    for text in _strings(loaded.meta):
        assert not os.path.isabs(text) and str(Path.home()) not in text, text


def test_a_source_beneath_the_plan_s_folder_is_recorded_relative(tmp_path):
    task = tmp_path / "tasks" / "short.toml"
    task.parent.mkdir()
    shutil.copy(SHORT_TASK, task)
    result = redres.plan(redres.load("3prrr", variant="3RRR"), task)
    loaded = Plan.load(result.save(tmp_path / "plan.npz"))
    assert loaded.meta["task_source"] == "tasks/short.toml"


def test_the_variant_used_is_recorded(short_plan, tmp_path):
    assert Plan.load(short_plan.save(tmp_path / "plan.npz")).meta["variant"] == "3PRRR"  # the default, named


def test_q_names_must_match_the_columns(short_plan, tmp_path):
    broken = Plan(**{**short_plan.__dict__, "q_names": short_plan.q_names[:-1]})
    with pytest.raises(PlanFileError, match="q: 12 columns, but 11 q_names"):
        broken.save(tmp_path / "plan.npz")
    assert not list(tmp_path.iterdir())
