"""The meshcat viewer: the scene holds the robot's geometry, and every configuration shown
closes the loops, rebuilt from the transforms sent to the meshcat server (not from the plan)."""

from __future__ import annotations

import shutil
import socket

import numpy as np
import pinocchio as pin
import pytest
import umsgpack
from lxml import etree

import redres
from redres import viewer
from redres.exceptions import DescriptionError
from redres.model.loading import robots_directory
from redres.viewer.sliders import Sliders



@pytest.fixture(scope="module")
def prrr():
    return redres.load("3prrr", variant="3PRRR")


@pytest.fixture(scope="module")
def prrr_plan(prrr):
    return redres.plan(prrr)


@pytest.fixture()
def server():
    with viewer.ViewerServer() as started:
        yield started


class Recorder:
    """The commands a visualizer sends, as the server receives them (msgpack round trip)."""

    def __init__(self, visualizer):
        self.commands: list[dict] = []
        window = visualizer.window
        send = window.send

        def recording_send(command):
            self.commands.append(umsgpack.unpackb(umsgpack.packb(command.lower())))
            send(command)

        window.send = recording_send

    def of_type(self, kind: str) -> list[dict]:
        return [c for c in self.commands if c["type"] == kind]


def _matrix(command: dict) -> np.ndarray:
    return np.array(command["matrix"], dtype=float).reshape(4, 4).T


def _world(path: str, transforms: dict[str, np.ndarray]) -> np.ndarray:
    """A node's world transform: the product of its ancestors' transforms and its own."""
    parts = path.strip("/").split("/")
    result = np.eye(4)
    for k in range(1, len(parts) + 1):
        result = result @ transforms.get("/" + "/".join(parts[:k]), np.eye(4))
    return result


def _displays(commands: list[dict], first_path: str) -> list[dict[str, np.ndarray]]:
    """The transforms in force after each display: a display begins where ``first_path`` is sent again."""
    transforms: dict[str, np.ndarray] = {}
    shown = []
    for command in commands:
        if command["type"] != "set_transform":
            continue
        if command["path"] == first_path and transforms.get(first_path) is not None:
            shown.append(dict(transforms))
        transforms[command["path"]] = _matrix(command)
    shown.append(dict(transforms))
    return shown


def _cut_gaps(robot, scene, transforms: dict[str, np.ndarray], geometry=None) -> np.ndarray:
    """Per loop cut, the distance [m] and the axis misalignment between its two frames, from the
    sent transforms of the link shapes that carry them (the shapes' placements on their joints
    read from the URDF by Pinocchio, the cut's placement from the description)."""
    if geometry is None:
        geometry = pin.buildGeomFromUrdfString(robot.model, robot.description.urdf, pin.GeometryType.VISUAL)
    carried = {}
    for shape in geometry.geometryObjects:
        carried.setdefault(shape.parentJoint, shape)
    gaps = []
    for loop in robot.loops:
        ends = []
        for frame_id in (loop.parent_frame, loop.child_frame):
            frame = robot.model.frames[frame_id]
            shape = carried[frame.parentJoint]
            sent = _world("/meshcat/" + scene.visual_path(shape.name), transforms)
            joint = sent @ shape.placement.inverse().homogeneous
            ends.append(joint @ frame.placement.homogeneous)
        parent, child = ends
        axis_gap = np.linalg.norm(parent[:3, :3] @ loop.parent_axis - child[:3, :3] @ loop.child_axis)
        gaps.append([np.linalg.norm(parent[:3, 3] - child[:3, 3]), axis_gap])
    return np.array(gaps)


def _urdf_boxes(urdf: str) -> list[tuple[float, ...]]:
    root = etree.fromstring(urdf.encode())
    return sorted(tuple(round(float(v), 9) for v in box.get("size").split())
                  for box in root.iterfind("link/visual/geometry/box"))


@pytest.mark.slow  # plans the 3PRRR (numba compiles on a fresh machine)
def test_scene_holds_the_geometry_and_playback_closes_the_loops(prrr, prrr_plan, server):
    recorder = Recorder(server.visualizer)
    scenes = viewer.show(server, prrr, prrr_plan, speed=2.0)
    scene = scenes[0]
    objects = {c["path"]: c["object"] for c in recorder.of_type("set_object")}
    visuals = {p: o for p, o in objects.items() if p.startswith("/meshcat/robot/visuals/")}
    urdf_visuals = etree.fromstring(prrr.description.urdf.encode()).findall("link/visual")
    assert len(visuals) == len(urdf_visuals) > 0
    sent_boxes = sorted(tuple(round(o["geometries"][0][k], 9) for k in ("width", "height", "depth"))
                        for o in visuals.values() if o["geometries"][0]["type"] == "BoxGeometry")
    assert sent_boxes == _urdf_boxes(prrr.description.urdf)
    for loop in prrr.loops:
        assert f"/meshcat/{scene.cut_path(loop.name, 'parent')}" in objects
    for joint in prrr.redundant_names:
        assert f"/meshcat/{scene.stroke_path(joint)}" in objects
    assert f"/meshcat/{scene.task_path}" in objects

    first = "/meshcat/" + scene.visual_path(scene.geometry.geometryObjects[0].name)
    displays = _displays(recorder.commands, first)
    assert len(displays) >= 30  # the home, then 2 s of plan at 2x and 30 frames/s
    moved = []
    for transforms in displays:
        gaps = _cut_gaps(prrr, scene, transforms)
        assert gaps.max() < 1e-9
        platform = _world("/meshcat/" + scene.platform[0], transforms)[:3, 3]
        moved.append(platform)
    span = np.ptp(np.array(moved), axis=0)
    assert span[:2].max() > 0.05  # the platform travelled: the displays are the plan's, not the home repeated


def test_the_loop_check_sees_an_open_loop(prrr, server):
    recorder = Recorder(server.visualizer)
    scene = viewer.RobotScene(prrr, server.visualizer)
    q = prrr.q_home.copy()
    q[prrr.model.joints[prrr.model.getJointId("theta_1")].idx_q] += 0.1
    scene.show(q)
    first = "/meshcat/" + scene.visual_path(scene.geometry.geometryObjects[0].name)
    gaps = _cut_gaps(prrr, scene, _displays(recorder.commands, first)[-1])
    assert gaps[0, 0] > 0.01 and gaps[1:].max() < 1e-9


@pytest.mark.slow  # plans the 3PRRR (numba compiles on a fresh machine)
def test_animation_frames_close_the_loops(prrr, prrr_plan, server):
    scene = viewer.RobotScene(prrr, server.visualizer)
    trajectory = viewer.Trajectory.from_plan(prrr_plan)
    lowered = umsgpack.unpackb(umsgpack.packb(viewer.animation([scene], [trajectory]).lower()))
    tracks = {entry["path"]: {t["name"]: [k["value"] for k in t["keys"]] for t in entry["clip"]["tracks"]}
              for entry in lowered}
    frames = len(next(iter(tracks.values()))[".position"])
    assert frames == 61  # 2 s at 30 frames/s, both ends
    colours = np.array(tracks["/meshcat/" + scene.platform[0]][".material.color"])
    assert len(colours) == frames and np.ptp(colours, axis=0).max() > 0  # the colour follows 1/cond(A)
    for k in range(frames):
        transforms = {}
        for path, values in tracks.items():
            if ".position" in values:
                x, y, z, w = values[".quaternion"][k]
                matrix = np.eye(4)
                matrix[:3, :3] = pin.Quaternion(w, x, y, z).matrix()
                matrix[:3, 3] = values[".position"][k]
                transforms[path] = matrix
        assert _cut_gaps(prrr, scene, transforms).max() < 1e-9


def _listening(port: int) -> bool:
    with socket.socket() as probe:
        return probe.connect_ex(("127.0.0.1", port)) == 0


def _listening_addresses(port: int) -> set[str]:
    """Local addresses of the TCP sockets listening on ``port`` (Linux's /proc/net/tcp)."""
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        with open(table) as stream:
            for line in list(stream)[1:]:
                local, state = line.split()[1], line.split()[3]
                address, hex_port = local.rsplit(":", 1)
                if state == "0A" and int(hex_port, 16) == port:
                    found.add(address)
    return found


@pytest.mark.slow
def test_server_on_localhost_only_and_closed_after():
    with viewer.ViewerServer() as started:
        ports = [int(started.web_url.split(":")[2].split("/")[0]), int(started.zmq_url.rsplit(":", 1)[1])]
        for port in ports:
            assert _listening(port)
            assert _listening_addresses(port) == {"0100007F"}  # 127.0.0.1, nothing else
    for port in ports:
        assert not _listening(port)


def test_robot_without_visuals_drawn_with_simple_shapes(tmp_path, server):
    folder = tmp_path / "bare_five_bar"
    shutil.copytree(robots_directory() / "five_bar", folder)
    urdf = folder / "five_bar.urdf"
    root = etree.parse(str(urdf))
    for visual in root.iterfind(".//visual"):
        visual.getparent().remove(visual)
    root.write(str(urdf))
    robot = redres.load(folder)
    recorder = Recorder(server.visualizer)
    scene = viewer.RobotScene(robot, server.visualizer)
    assert pin.buildGeomFromUrdfString(robot.model, robot.description.urdf, pin.GeometryType.VISUAL).ngeoms == 0
    cylinders = [c for c in recorder.of_type("set_object") if "/visuals/" in c["path"]
                 and c["object"]["geometries"][0]["type"] == "CylinderGeometry"]
    moving = {robot.model.names[j] for j in range(1, robot.model.njoints)}
    assert {c["path"].split("/")[-1].split("::")[0] for c in cylinders} == moving  # a bar on every moving body
    first = "/meshcat/" + scene.visual_path(scene.geometry.geometryObjects[0].name)
    gaps = _cut_gaps(robot, scene, _displays(recorder.commands, first)[-1], geometry=scene.geometry)
    assert gaps[:, 0].max() < 1e-9


def test_sliders_move_the_closed_mechanism(prrr, server):
    scene = viewer.RobotScene(prrr, server.visualizer)
    sliders = Sliders(server, scene)
    recorder = Recorder(server.visualizer)
    assert sliders.apply({"zeta_1": 0.1, "task rz": 0.05})
    first = "/meshcat/" + scene.visual_path(scene.geometry.geometryObjects[0].name)
    transforms = _displays(recorder.commands, first)[-1]
    assert _cut_gaps(prrr, scene, transforms).max() < 1e-9
    carriage = _world("/meshcat/" + scene.visual_path("carriage_1_0"), transforms)[:3, 3]
    guide = _world("/meshcat/" + scene.visual_path("guide_1_0"), transforms)
    along = guide[:3, :3].T @ (carriage - guide[:3, 3])  # the carriage on its guide, in the guide's frame
    assert along[0] == pytest.approx(0.1, abs=1e-9)
    platform = _world("/meshcat/" + scene.visual_path("platform_0"), transforms)
    assert np.arctan2(platform[1, 0], platform[0, 0]) == pytest.approx(0.05, abs=1e-9)
    status = [c for c in recorder.of_type("set_control") if c["name"] == "status"][-1]["value"]
    expected = prrr.singularity_indicators(sliders.q)["type2"]
    assert status == f"1/cond(A) = {expected:.4g}"
    before = sliders.q.copy()
    assert not sliders.apply({"task x": 5.0})  # out of reach: stays, says so
    assert np.array_equal(sliders.q, before)
    assert [c for c in recorder.of_type("set_control") if c["name"] == "status"][-1]["value"].startswith("not reached")


_TETRAHEDRON = "solid t\n" + "".join(
    "facet normal 0 0 0\nouter loop\n" + "".join(f"vertex {v}\n" for v in face) + "endloop\nendfacet\n"
    for face in [("0 0 0", "0.1 0 0", "0 0.02 0"), ("0 0 0", "0.1 0 0", "0 0 0.01"), ("0 0 0", "0 0.02 0", "0 0 0.01"),
                 ("0.1 0 0", "0 0.02 0", "0 0 0.01")]) + "endsolid t\n"


def test_a_users_robot_with_a_mesh(tmp_path, server):
    folder = tmp_path / "meshy"
    shutil.copytree(robots_directory() / "five_bar", folder)
    (folder / "meshes").mkdir()
    mesh = folder / "meshes" / "bar.stl"
    mesh.write_text(_TETRAHEDRON)
    urdf = folder / "five_bar.urdf"
    box = '<geometry><box size="0.17 0.02 0.01"/></geometry>'
    assert box in urdf.read_text()
    urdf.write_text(urdf.read_text().replace(box, '<geometry><mesh filename="package://meshy/meshes/bar.stl"/>'
                                                  '</geometry>', 1))
    robot = redres.load(folder)
    recorder = Recorder(server.visualizer)
    scene = viewer.RobotScene(robot, server.visualizer)
    sent = {c["path"]: c["object"]["geometries"][0] for c in recorder.of_type("set_object")}
    drawn = sent["/meshcat/" + scene.visual_path("link1_0")]
    assert drawn["format"] == "stl" and drawn["data"].data == mesh.read_bytes()
    mesh.unlink()
    with pytest.raises(DescriptionError, match=r"five_bar.urdf.*meshes/bar.stl"):
        viewer.RobotScene(robot, server.visualizer)
