"""Every bad input of issue 17's lists is refused: one line and status 2 on the command line,
a redres exception in the library, naming the file, the field and what was found."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from bundled import load_variant

import redres
from redres import cli
from redres.exceptions import ConfigError, DescriptionError, InputError, RedresError
from redres.formats import CONFIG_SECTIONS, ROBOT_YAML_KEYS, TASK_TOML_KEYS, nearest
from redres.model.description import expand_xacro, read_description
from redres.model.loading import bundled_robots
from redres.planning.config import load_config
from redres.tasks import load_task

FIVE_BAR_TASK = 'coordinates = ["x", "y"]\ndt = 0.01\nposes = [[0.0, 0.25], [0.01, 0.26]]\ndurations = [0.1]\n'
BINARY = bytes(range(256)) * 4


def run(capsys, *argv: str) -> tuple[int, str]:
    """Status and stderr of the command line run in this process."""
    status = cli.main([str(a) for a in argv])
    return status, capsys.readouterr().err


def assert_one_line(stderr: str, *fragments: str) -> None:
    assert stderr.count("\n") == 1 and stderr.startswith("redres: error: "), stderr
    assert "Traceback" not in stderr
    for fragment in fragments:
        assert fragment in stderr, (fragment, stderr)


@pytest.fixture
def five_bar(tmp_path):
    """A copy of the bundled five-bar (URDF + robot.yaml) to edit, and a valid task for it."""
    folder = tmp_path / "five_bar"
    shutil.copytree(bundled_robots()["five_bar"].parent, folder)
    (tmp_path / "task.toml").write_text(FIVE_BAR_TASK)
    return folder


@pytest.fixture(scope="module")
def prrr_urdf() -> str:
    return expand_xacro(bundled_robots()["3prrr"], {"variant": "3PRRR"})


def _edit(path, old: str, new: str) -> None:
    text = path.read_text()
    assert old in text, old
    path.write_text(text.replace(old, new, 1))


# ------------------------------------------------------------- files of every kind

@pytest.mark.parametrize("option, name, content, message", [
    ("--task", "task.toml", BINARY, "not a text file"),
    ("--task", "task.toml", b"coordinates = [x\n", "not valid TOML"),
    ("--task", "task.csv", BINARY, "not a text file"),
    ("--task", "task.csv", b"t,x,y\n0,0,\x000.25\n0.01,0,0.25\n", "line 2: not a number"),
    ("--task", "task.csv", b"t,x,y\n0,0,0.25\n", "expected at least two samples, found 1"),
    ("--task", "task.csv", b'"t,x\n0,1', "expected a header"),
    ("--config", "config.toml", BINARY, "not a text file"),
    ("--config", "config.toml", b"[costs\n", "not valid TOML"),
    ("--task", "folder.toml", None, ""),
    ("--config", "folder.toml", None, ""),
], ids=["binary task", "malformed task", "binary csv", "csv with NUL", "one-sample csv", "csv quote",
        "binary config", "malformed config", "task folder", "config folder"])
def test_bad_task_and_config_files_on_the_command_line(capsys, tmp_path, five_bar, option, name, content, message):
    path = tmp_path / name
    if content is None:
        path.mkdir()
    else:
        path.write_bytes(content)
    others = ["--task", tmp_path / "task.toml"] if option == "--config" else []
    status, stderr = run(capsys, "plan", five_bar / "five_bar.urdf", option, path, *others,
                         "--out", tmp_path / "plan.npz")
    assert status == 2
    assert_one_line(stderr, str(path), message)
    assert not (tmp_path / "plan.npz").exists()


@pytest.mark.parametrize("content, message", [
    (BINARY, "not a readable XML description"),
    (b"<robot name='x'><link name='a'></robot>", "not a readable XML description"),
    (b"<?xml version='1.0'?><!DOCTYPE r [<!ENTITY e SYSTEM 'file:///etc/passwd'>]><robot name='&e;'/>",
     "DescriptionError"),
], ids=["binary", "malformed", "external entity"])
def test_bad_urdf_files(capsys, tmp_path, content, message):
    path = tmp_path / "robot.urdf"
    path.write_bytes(content)
    status, stderr = run(capsys, "inspect", path)
    assert status == 2
    assert_one_line(stderr, str(path))
    assert "root:" not in stderr  # an external entity is never read
    if message != "DescriptionError":
        assert message in stderr


def test_robot_folder_without_description(capsys, tmp_path):
    status, stderr = run(capsys, "inspect", tmp_path)
    assert status == 2
    assert_one_line(stderr, "neither a bundled robot")


# ------------------------------------------------------------- robot.yaml and <redres>

@pytest.mark.parametrize("old, new, fragments", [
    ("closed_loop: [['closedloop_A', 'closedloop_B']]", "closed_loop: 5", ["closed_loop", "expected a list"]),
    ("home: {mot1: 2.274135, elbow1: -1.529118, mot2: 0.867457, elbow2: 1.529118}", "home: [1, 2]",
     ["home", "expected a mapping"]),
    ("mot1: 2.274135", "mot1: .nan", ["home: mot1", "expected a finite number, found nan"]),
    ("mot1: 2.274135", "mot1: fast", ["home: mot1", "expected a number, found str 'fast'"]),
    ("type: ['3d']", "type: ['4d']", ["type", "'4d'"]),
    ("type: ['3d']", "type: 3d", ["type", "expected a list"]),
    ("name_mot: ['mot1', 'mot2']", "name_mot: mot1", ["name_mot", "expected a list of names"]),
    ("task_frame: effector", "task_frame: [effector]", ["task_frame", "expected a frame name"]),
    ("name_mot:", "name_mots:", ["unknown key 'name_mots'", "did you mean 'name_mot'?"]),
], ids=["closed_loop 5", "home list", "home nan", "home string", "type 4d", "type not list", "name_mot string",
        "task_frame list", "unknown key"])
def test_bad_robot_yaml(capsys, five_bar, old, new, fragments):
    _edit(five_bar / "robot.yaml", old, new)
    status, stderr = run(capsys, "inspect", five_bar / "five_bar.urdf")
    assert status == 2
    assert_one_line(stderr, str(five_bar / "robot.yaml"), *fragments)


@pytest.mark.parametrize("content", [BINARY, b"closed_loop: [[a, b]\n", b"- 1\n- 2\n"],
                         ids=["binary", "malformed", "a list"])
def test_robot_yaml_that_is_not_a_mapping(capsys, five_bar, content):
    (five_bar / "robot.yaml").write_bytes(content)
    status, stderr = run(capsys, "inspect", five_bar / "five_bar.urdf")
    assert status == 2
    assert_one_line(stderr, str(five_bar / "robot.yaml"))
    assert "not valid YAML" in stderr or "expected a mapping" in stderr


def test_robot_yaml_types_in_upper_case_are_read(five_bar):
    _edit(five_bar / "robot.yaml", "type: ['3d']", "type: ['3D']")
    assert redres.load(five_bar / "five_bar.urdf").loops[0].type == "spherical"


@pytest.mark.parametrize("old, new, fragments", [
    ('<joint name="alpha" value="0"/>', '<joint name="alpha" value="nan"/>',
     ["<joint name='alpha'>", "value='nan': expected a finite number"]),
    ('<joint name="alpha" value="0"/>', '<joint name="alpha" value="zero"/>', ["value='zero' is not a number"]),
    ('<task coordinates=', '<tasks coordinates=', ["unknown element 'tasks'", "did you mean 'task'?"]),
], ids=["home nan", "home word", "unknown element"])
def test_bad_redres_metadata(capsys, tmp_path, prrr_urdf, old, new, fragments):
    path = tmp_path / "robot.urdf"
    assert old in prrr_urdf
    path.write_text(prrr_urdf.replace(old, new, 1))
    status, stderr = run(capsys, "inspect", path)
    assert status == 2
    assert_one_line(stderr, str(path), *fragments)


def _replace_limit(urdf: str, joint: str, replacement: str) -> str:
    """``urdf`` with the ``<limit .../>`` of ``joint`` replaced."""
    start = urdf.index(f'<joint name="{joint}"')
    limit = urdf.index("<limit", start)
    return urdf[:limit] + replacement + urdf[urdf.index("/>", limit) + 2:]


@pytest.mark.parametrize("joint, replacement, fragments", [
    ("zeta_1", '<limit lower="0.1" upper="0.1" effort="1" velocity="1"/>',
     ["zeta_1", "lower = 0.1 is not below upper = 0.1", "type='fixed'"]),
    ("beta_2", '<limit lower="1" upper="-1" effort="1" velocity="1"/>',
     ["beta_2", "lower = 1 is not below upper = -1"]),
    ("zeta_2", '<limit lower="-0.2" upper="0.2" effort="1" velocity="0"/>',
     ["actuated joint 'zeta_2' needs a velocity limit > 0", "found 0"]),
    ("zeta_1", '<limit effort="1" velocity="1"/>',
     ["redundant joint 'zeta_1' needs position limits", "no lower and upper"]),
    ("zeta_3", '<limit upper="1" effort="1" velocity="1"/>', ["redundant joint 'zeta_3'", "no lower"]),
    ("zeta_1", '<limit lower="-0.2" upper="inf" effort="1" velocity="1"/>', ["upper='inf': expected a finite"]),
], ids=["lower = upper", "lower > upper", "velocity 0", "redundant no lower/upper", "redundant no lower", "inf"])
def test_joint_limits_that_are_refused(capsys, tmp_path, prrr_urdf, joint, replacement, fragments):
    path = tmp_path / "robot.urdf"
    path.write_text(_replace_limit(prrr_urdf, joint, replacement))
    status, stderr = run(capsys, "inspect", path)
    assert status == 2
    assert_one_line(stderr, str(path), f"<joint name='{joint}'>", *fragments)


def test_a_revolute_motor_without_position_limits_is_unbounded(tmp_path, prrr_urdf):
    """theta_1 (not redundant) with <limit effort velocity> only: unbounded, not [0, 0]; same kinematics."""
    path = tmp_path / "robot.urdf"
    path.write_text(_replace_limit(prrr_urdf, "theta_1", '<limit effort="1" velocity="3"/>'))
    robot, reference = redres.load(path), load_variant("3PRRR")
    index = robot.model.joints[robot.model.getJointId("theta_1")].idx_q
    assert robot.lower[index] == -np.inf and robot.upper[index] == np.inf
    others = np.delete(np.arange(robot.model.nq), index)
    np.testing.assert_array_equal(robot.lower[others], reference.lower[others])
    pose, zeta = [0.01, -0.02, 0.1], [0.01, 0.0, -0.01]
    np.testing.assert_allclose(robot.inverse_kinematics(pose, zeta), reference.inverse_kinematics(pose, zeta),
                               atol=1e-10)


def test_prismatic_joint_with_zero_axis(capsys, tmp_path, prrr_urdf):
    start = prrr_urdf.index('<joint name="zeta_1"')
    axis = prrr_urdf.index("<axis", start)
    end = prrr_urdf.index("/>", axis) + 2
    path = tmp_path / "robot.urdf"
    path.write_text(prrr_urdf[:axis] + '<axis xyz="0 0 0"/>' + prrr_urdf[end:])
    status, stderr = run(capsys, "inspect", path)
    assert status == 2
    assert_one_line(stderr, "<joint name='zeta_1'>", "non-zero axis")


# ------------------------------------------------------------- tasks

@pytest.mark.parametrize("old, new, fragments", [
    ('coordinates = ["x", "y"]', 'coordinates = "x y"', ["coordinates: expected a list, found str"]),
    ('coordinates = ["x", "y"]', 'coordinates = [1, 2]', ["coordinates: expected a list of distinct names"]),
    ("dt = 0.01", 'dt = "0.01"', ["dt: expected a number, found str '0.01'"]),
    ("dt = 0.01", "dt = true", ["dt: expected a number, found bool True"]),
    ("durations = [0.1]", "durations = [0.1]\nduration = 2.0", ["unknown key 'duration'", "did you mean 'durations'?"]),
    ("durations = [0.1]", 'durations = ["0.1"]', ["durations[0]: expected a number, found str"]),
    ("durations = [0.1]", "durations = 0.1", ["durations: expected a list, found float"]),
    ("[0.01, 0.26]]", "[0.01, true]]", ["poses[1][1] (y): expected a number, found bool"]),
    ("[0.01, 0.26]]", "[0.01, nan]]", ["poses[1][1] (y): expected a finite number, found nan"]),
    ("poses = [[0.0, 0.25], [0.01, 0.26]]", "poses = 3", ["poses: expected a list, found int"]),
    ("dt = 0.01", "dt = 5e-11", ["would need 2e+09 samples", "at most 1,000,000"]),
], ids=["coordinates string", "coordinates numbers", "dt string", "dt bool", "unknown key", "duration string",
        "durations not a list", "pose bool", "pose nan", "poses int", "2e9 samples"])
def test_bad_task_fields_on_the_command_line(capsys, tmp_path, five_bar, old, new, fragments):
    task = tmp_path / "task.toml"
    _edit(task, old, new)
    status, stderr = run(capsys, "plan", five_bar / "five_bar.urdf", "--task", task, "--out", tmp_path / "p.npz")
    assert status == 2
    assert_one_line(stderr, str(task), *fragments)


def test_task_size_is_checked_before_allocating(tmp_path, monkeypatch):
    """The 2e9-sample task is refused before any array of its size exists."""
    import redres.tasks as tasks

    monkeypatch.setattr(tasks, "quintic_segments", lambda *a: pytest.fail("sampled before the size check"))
    path = tmp_path / "task.toml"
    path.write_text(FIVE_BAR_TASK.replace("dt = 0.01", "dt = 5e-11"))
    with pytest.raises(ConfigError, match="would need"):
        load_task(path)


@pytest.mark.parametrize("load, kind", [(load_task, "task"), (load_config, "config")])
def test_a_folder_is_not_a_task_nor_a_config(tmp_path, load, kind):
    folder = tmp_path / f"{kind}.toml"
    folder.mkdir()
    with pytest.raises(ConfigError, match=f"is a folder, expected a {kind} file"):
        load(folder)


def test_dt_override_is_checked(tmp_path):
    path = tmp_path / "task.toml"
    path.write_text(FIVE_BAR_TASK)
    for bad in ("0.01", True, float("nan"), -1.0):
        with pytest.raises(ConfigError, match="dt: expected"):
            load_task(path, dt=bad)


# ------------------------------------------------------------- configs

@pytest.mark.parametrize("text, fragments", [
    ("costs = 5\n", ["costs: expected a table [costs], found int"]),
    ("cost_options = [1]\n", ["cost_options: expected a table"]),
    ("[cost_options]\njacobian_isotropy = 5\n", ["[cost_options] jacobian_isotropy: expected a table of options"]),
    ('imports = "os"\n', ["imports: expected a list of module names, found 'os'"]),
    ('[costs]\nlink_distance = "1.0"\n', ["[costs] link_distance: expected a number, found str"]),
    ("[costs]\nlink_distance = true\n", ["[costs] link_distance: expected a number, found bool"]),
    ("[smoothing]\ncr = false\n", ["[smoothing] cr: expected a number, found bool"]),
    ('[smoothing]\nmethod = 3\n', ["[smoothing] method: expected one of ddp, banded, qp, found 3"]),
    ("[smoothing]\ncrr = 1.0\n", ["[smoothing] unknown key 'crr'", "did you mean 'cr'?"]),
    ("[limits]\njerk = 0.0\n", ["[limits] jerk: expected a number > 0, found 0"]),
    ("[limits]\nvelocity = [0.2, 0.0, 0.2]\n", ["[limits] velocity[1]: expected a number > 0, found 0"]),
    ("[limits]\nvelocity = []\n", ["[limits] velocity: expected a number or a non-empty list"]),
    ("[limits]\naccelerations = 1.0\n", ["unknown key 'accelerations'", "did you mean 'acceleration'?"]),
    ("[limit]\njerk = 1.0\n", ["unknown section 'limit'", "did you mean 'limits'?"]),
    ("limits = 3\n", ["limits: expected a table [limits]"]),
], ids=["costs int", "cost_options list", "cost option int", "imports string", "weight string", "weight bool",
        "smoothing bool", "method int", "smoothing typo", "zero jerk", "zero velocity", "empty list", "limits typo",
        "section typo", "limits int"])
def test_bad_configs(tmp_path, text, fragments):
    path = tmp_path / "config.toml"
    path.write_text(text)
    with pytest.raises(ConfigError) as error:
        load_config(path)
    message = str(error.value)
    assert message.startswith(str(path)) and "\n" not in message
    for fragment in fragments:
        assert fragment in message, (fragment, message)


@pytest.mark.parametrize("text, fragments", [
    ("[limits]\njerk = [1.0, 2.0]\n", ["[limits] jerk: expected one number or a list of 3 (zeta_1, zeta_2, zeta_3), "
                                       "found a list of 2"]),
    ("[cost_options.jacobian_isotropy]\nscale = 2.0\n", ["jacobian_isotropy", "takes no options", "scale"]),
], ids=["limits length", "unknown cost option"])
def test_config_errors_found_at_plan_time(capsys, tmp_path, text, fragments):
    load_variant("3PRRR")  # the robot's load, cached for the command below
    path = tmp_path / "config.toml"
    path.write_text(text)
    status, stderr = run(capsys, "plan", "3prrr", "--variant", "3PRRR", "--config", path,
                         "--out", tmp_path / "plan.npz")
    assert status == 2
    assert_one_line(stderr, *fragments)


# ------------------------------------------------------------- library inputs

@pytest.mark.parametrize("call, fragment", [
    (lambda r: r.inverse_kinematics([0.0, np.nan, 0.0], [0.0, 0.0, 0.0]), "pose"),
    (lambda r: r.inverse_kinematics([0.0, 0.0, 0.0], [0.0, np.inf, 0.0]), "redundant"),
    (lambda r: r.inverse_kinematics([0.0, 0.0, 0.0], [0.0, 0.0, 0.0], q_guess=np.full(r.model.nq, np.nan)),
     "q_guess"),
    (lambda r: r.inverse_kinematics([0.0, 0.0, 0.0], [0.0, 0.0, 0.0], q_guess=np.zeros(3)), "q_guess"),
    (lambda r: r.inverse_kinematics_path(np.zeros((3, 3)), np.full((3, 3), np.nan)), "redundant"),
    (lambda r: r.forward_kinematics([np.nan] * 6), "actuated"),
    (lambda r: r.forward_kinematics([0.0] * 6, q_guess=np.full(r.model.nq, np.inf)), "q_guess"),
    (lambda r: r.inverse_kinematics(["a", "b", "c"], [0.0, 0.0, 0.0]), "pose"),
], ids=["pose nan", "redundant inf", "q_guess nan", "q_guess shape", "path nan", "fk nan", "fk guess inf",
        "pose strings"])
def test_kinematics_refuse_nan_inf_and_bad_shapes(call, fragment):
    robot = load_variant("3PRRR")
    with pytest.raises(InputError, match=fragment) as error:
        call(robot)
    assert isinstance(error.value, RedresError) and isinstance(error.value, ValueError)


# ------------------------------------------------------------- the schemas

def test_schemas_name_the_keys_the_loaders_read():
    """A file with every key of its schema loads: the schema and the loader agree."""
    assert set(TASK_TOML_KEYS) == {"name", "coordinates", "poses", "durations", "dt", "profile"}
    assert set(CONFIG_SECTIONS["limits"]) == {"jerk", "acceleration", "velocity"}
    assert {"closed_loop", "type", "name_mot", "joint_name", "joint_type"} <= set(ROBOT_YAML_KEYS)
    assert nearest("duration", TASK_TOML_KEYS) == "durations"
    assert nearest("zzzz", TASK_TOML_KEYS) is None


def test_every_config_section_and_key_is_accepted(tmp_path):
    path = tmp_path / "config.toml"
    path.write_text('imports = []\n[costs]\njacobian_isotropy = 1.0\n[cost_options]\n'
                    '[smoothing]\nmethod = "banded"\ncr = 1.0\nca = 1.0\ncfv = 1.0\ncfa = 1.0\n'
                    '[limits]\njerk = 1.0\nacceleration = [1.0, 2.0, 3.0]\nvelocity = 0.5\n'
                    '[gradient_projection]\ntolerance = 1e-9\naccuracy = 1e-6\n')
    config = load_config(path)
    assert config.method == "banded" and config.limits["acceleration"] == [1.0, 2.0, 3.0]
    assert config.limit("velocity", ["a", "b"]).tolist() == [0.5, 0.5]
    assert config.limit("jerk", ["a"]).tolist() == [1.0]
    with pytest.raises(ConfigError, match="list of 3"):
        config.limit("acceleration", ["a", "b"])


@pytest.mark.parametrize("content, message", [
    (BINARY, "not a text file"), (b"<robot name='x'><link name='a'></robot>", "not well-formed XML"),
    (b"<robot name='x'><link name='a'/><joint name='j' type='revolute'><parent link='a'/>", "not well-formed"),
])
def test_description_errors_are_description_errors(tmp_path, content, message):
    path = tmp_path / "robot.urdf"
    path.write_bytes(content)
    with pytest.raises(DescriptionError, match=message):
        read_description(path)
