"""The robot and its limits in meshcat: animation of a trajectory, live view of a loop.

Scene tree:

* ``robot/visuals/...``: the robot's visual geometry (Pinocchio's ``MeshcatVisualizer``);
* ``limits/<row>_<min|max>``: a translucent plate on the plane ``n . x = P`` of every
  finite bound ``P`` of a Cartesian row (point boxes, half-spaces);
* ``path/desired``, ``path/trace``: the desired task path and the end-effector trace;
* ``path/target``: the desired pose (a triad) of a task with angular components;
* ``path/level2``, ...: the desired pose (a smaller triad) of each frame level below the first;
* ``points/<name>/free`` and ``points/<name>/saturated``: a sphere per control
  point, green while free, red while one of its rows is saturated or limits the scale.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from pathlib import Path

import meshcat
import meshcat.geometry as g
import meshcat.transformations as tf
import numpy as np
import pinocchio as pin
from meshcat.animation import Animation, AnimationFrameVisualizer
from meshcat.visualizer import ViewerWindow
from pinocchio.visualize import MeshcatVisualizer

from sns_pin.controller import Controller
from sns_pin.exceptions import InputError
from sns_pin.simulation.trajectory import Trajectory
from sns_pin.viewer.server import LOCALHOST, ViewerServer

FREE_COLOR = 0x2CA02C
SATURATED_COLOR = 0xD62728
LIMIT_COLOR = 0xD62728
PATH_COLOR = 0x1F77B4
TRACE_COLOR = 0xFF7F0E


class RobotScene:
    """A controller's robot drawn in a meshcat visualizer.

    Args:
        controller: Gives the model, the task frame and the control points.
        viewer: A connected ``meshcat.Visualizer``.
        animated: The spheres' visibility will be driven by an animation only
            (setting it directly as well races with the animation's tracks).
    """

    def __init__(self, controller: Controller, viewer: meshcat.Visualizer, animated: bool = False) -> None:
        self.controller = controller
        self.viewer = viewer
        model = controller.model
        self.pin_viewer = MeshcatVisualizer(model, None, controller.robot.load_visual_model())
        self.pin_viewer.initViewer(viewer=viewer)
        self.pin_viewer.loadViewerModel(rootNodeName="robot")
        self._data = model.createData()
        self._task_frame = controller.robot.frame_id(controller.config.task.frame)
        radius = 0.05
        viewer["/Background"].set_property("top_color", [0.97, 0.97, 0.97])
        viewer["/Background"].set_property("bottom_color", [0.82, 0.84, 0.88])
        for point in controller.control_points:
            for state, color in (("free", FREE_COLOR), ("saturated", SATURATED_COLOR)):
                viewer[f"points/{point.name}/{state}"].set_object(
                    g.Sphere(radius), g.MeshLambertMaterial(color=color, opacity=0.9, transparent=True)
                )
            if not animated:
                viewer[f"points/{point.name}/saturated"].set_property("visible", False)

    def frame_positions(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World positions (m) of the task frame (3,) and of every control point (r, 3) at ``q``."""
        pin.framesForwardKinematics(self.controller.model, self._data, q)
        points = np.array([self._data.oMf[p.frame_id].translation for p in self.controller.control_points])
        return self._data.oMf[self._task_frame].translation.copy(), points.reshape(-1, 3)

    def show(self, q: np.ndarray, target=None, saturated: np.ndarray | None = None) -> None:
        """Place the robot and the control points at ``q`` (in ``target``: a viewer or an animation frame)."""
        target = self.viewer if target is None else target
        self.pin_viewer.viewer = target
        try:
            self.pin_viewer.display(q)
        finally:
            self.pin_viewer.viewer = self.viewer
        _, points = self.frame_positions(q)
        for i, point in enumerate(self.controller.control_points):
            target[f"points/{point.name}"].set_transform(tf.translation_matrix(points[i]))
            if saturated is not None:
                _set_visible(target[f"points/{point.name}/free"], not saturated[i])
                _set_visible(target[f"points/{point.name}/saturated"], bool(saturated[i]))

    def draw_limits(self, trajectory: Trajectory, extent: tuple[np.ndarray, np.ndarray]) -> list:
        """A translucent plate on each distinct plane ``n . x = P`` of a Cartesian row's finite bound ``P``.

        Placed for the bounds in force at the first step; returns ``(node name, row, side)`` of every plate,
        for :meth:`place_limits` to move with the bounds in force at another step.
        """
        low, high = extent
        self._limit_size = float(np.max(np.maximum(high - low, 0.3)))
        self._limit_center = (low + high) / 2
        drawn, plates = set(), []
        for r in trajectory.cartesian_rows:
            for side, bounds in (("min", trajectory.position_min), ("max", trajectory.position_max)):
                values = bounds[:, r]
                key = (*trajectory.row_directions[0, r], values[0])
                if not np.isfinite(values).any() or (key in drawn and np.all(values == values[0])):
                    continue
                drawn.add(key)
                name = f"limits/{trajectory.row_names[r]}_{side}"
                self.viewer[name].set_object(
                    g.Box([self._limit_size, self._limit_size, 0.004]),
                    g.MeshLambertMaterial(color=LIMIT_COLOR, opacity=0.25, transparent=True),
                )
                plates.append((name, r, side))
        self.place_limits(trajectory, plates, 0)
        return plates

    def place_limits(self, trajectory: Trajectory, plates: list, k: int, target=None) -> None:
        """Move the plates to the bounds in force at step ``k`` (a bound switched off hides its plate)."""
        target = self.viewer if target is None else target
        center = self._limit_center
        for name, r, side in plates:
            n = trajectory.row_directions[k, r]
            value = (trajectory.position_min if side == "min" else trajectory.position_max)[k, r]
            if not np.isfinite(value):
                _set_visible(target[name], False)
                continue
            # A thin box whose local z is n, centred on the point of the plane nearest the scene's centre.
            pose = _frame_with_z(n)
            pose[:3, 3] = center + (value - n @ center) * n
            target[name].set_transform(pose)
            _set_visible(target[name], True)

    def draw_line(self, name: str, points: np.ndarray, color: int) -> None:
        """A polyline through ``points`` (k, 3), m."""
        if len(points) >= 2:
            self.viewer[name].set_object(
                g.Line(g.PointsGeometry(np.asarray(points, dtype=np.float32).T), g.LineBasicMaterial(color=color))
            )

    def set_camera(self, extent: tuple[np.ndarray, np.ndarray], top_view: bool) -> None:
        """Frame ``extent`` (m): from above for planar tasks, obliquely otherwise.

        meshcat's camera orbits the world origin (its target is not part of a
        saved scene), so the camera is moved back far enough to see all of
        ``extent`` around the origin.
        """
        reach = float(np.max(np.abs(np.concatenate(extent))))
        distance = 1.15 * reach + 0.3
        # The camera's frame is y-up: (x, z, -y) of the world.
        offset = [0.0, distance, 0.01] if top_view else [0.7 * distance, 0.45 * distance, 0.7 * distance]
        self.viewer["/Cameras/default/rotated/<object>"].set_property("position", offset)


def _frame_with_z(n: np.ndarray) -> np.ndarray:
    """A homogeneous transform (4, 4) whose rotation takes the z axis to the unit vector ``n``."""
    pose = np.eye(4)
    pose[:3, :3] = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), np.asarray(n, dtype=float)).matrix()
    return pose


def _set_visible(node, visible: bool) -> None:
    """``visible`` on a live node, or as a boolean track in an animation frame."""
    if isinstance(node, AnimationFrameVisualizer):
        node.set_property("visible", "boolean", visible)
    else:
        node.set_property("visible", visible)


def _saturated_points(controller: Controller, active_rows: np.ndarray) -> np.ndarray:
    """Which control points have a saturated row (of any kind), from one step's ``active`` (c,)."""
    points = np.array(controller.rows.points, dtype=object)
    saturated = set(points[np.asarray(active_rows, dtype=bool)])
    return np.array([point.name in saturated for point in controller.control_points], dtype=bool)


def build_animation(
    scene: RobotScene, trajectory: Trajectory, fps: int = 30, stop: Callable[[], bool] | None = None
) -> None:
    """Load ``trajectory`` into the scene as a meshcat animation (play, scrub, loop), with its limits and paths.

    ``stop`` is polled before each frame; True raises ``KeyboardInterrupt`` there.
    """
    controller = scene.controller
    picks = np.unique(np.round(np.arange(0, trajectory.t[-1] + 1e-12, 1.0 / fps) / trajectory.sampling_time))
    picks = picks[picks < len(trajectory)].astype(int)
    tip, points = zip(*(scene.frame_positions(trajectory.q[k]) for k in picks), strict=True)
    tip, points = np.array(tip), np.array(points).reshape(-1, 3)
    everything = np.vstack([tip, points, _joint_origins(scene, trajectory.q[picks])])
    extent = (everything.min(axis=0) - 0.1, everything.max(axis=0) + 0.1)

    desired = np.repeat(tip[:1], len(trajectory), axis=0)
    columns = ["xyz".index(c) for c in trajectory.task_components]
    desired[:, columns] = trajectory.x_des
    plates = scene.draw_limits(trajectory, extent)
    moving = [
        plate
        for plate in plates
        if not (
            np.all(trajectory.row_directions[:, plate[1]] == trajectory.row_directions[0, plate[1]])
            and np.all((bounds := getattr(trajectory, f"position_{plate[2]}")[:, plate[1]]) == bounds[0])
        )
    ]
    scene.draw_line("path/desired", desired[:: max(1, len(desired) // 500)], PATH_COLOR)
    scene.draw_line("path/trace", tip, TRACE_COLOR)
    if trajectory.angular_components:  # the desired pose of an orientation task, as a triad
        scene.viewer["path/target"].set_object(g.triad(0.12))
    lower = [k for k, name in enumerate(trajectory.level_names) if k and name != "posture"]
    for k in lower:  # each lower frame level's target, a smaller triad
        scene.viewer[f"path/level{k + 1}"].set_object(g.triad(0.08))
    scene.set_camera(extent, top_view=set(trajectory.task_components) <= {"x", "y"})

    animation = Animation(default_framerate=fps)
    for frame, k in enumerate(picks):
        if stop is not None and stop():
            raise KeyboardInterrupt
        with animation.at_frame(scene.viewer, frame) as target:
            scene.show(
                trajectory.q[k], target, _saturated_points(controller, trajectory.active[k] | trajectory.limiting[k])
            )
            scene.place_limits(trajectory, moving, k, target)
            if trajectory.angular_components:
                pose = np.eye(4)
                pose[:3, :3], pose[:3, 3] = trajectory.rotation_des[k], desired[k]
                target["path/target"].set_transform(pose)
            for level in lower:
                target[f"path/level{level + 1}"].set_transform(trajectory.level_target[k, level])
    scene.show(trajectory.q[0])
    scene.viewer.set_animation(animation, play=True, repetitions=1_000_000)


def _joint_origins(scene: RobotScene, qs: np.ndarray) -> np.ndarray:
    model, data = scene.controller.model, scene._data
    origins = []
    for q in qs:
        pin.forwardKinematics(model, data, q)
        origins += [data.oMi[j].translation.copy() for j in range(model.njoints)]
    return np.array(origins)


def export_html(controller: Controller, trajectory: Trajectory, path: str | Path, fps: int = 30, stop=None) -> Path:
    """Write a self-contained ``animation.html`` (plays offline, from ``file://``); ``stop``: see build_animation."""
    path = Path(path)
    with ViewerServer() as server:
        viewer = _connect(server)
        try:
            build_animation(RobotScene(controller, viewer, animated=True), trajectory, fps, stop)
            html = viewer.static_html()
        finally:
            _disconnect(viewer)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(html, encoding="utf-8")
    return path


class LiveViewer:
    """Shows ``q`` in the browser while a control loop runs, without slowing it.

    :meth:`update` only stores a copy of ``q`` (no drawing); a
    background thread draws the latest one at ``rate`` Hz.

    Args:
        controller: The controller whose robot is shown.
        rate: Drawing rate, Hz.
        host: Interface of the viewer's server; ``127.0.0.1`` unless exposing it on purpose.
        port: HTTP port, or ``None`` for the first free one from 7000.

    Example::

        with LiveViewer(controller) as live:
            print("open", live.url)
            for ...:
                q = ...
                live.update(q)
    """

    def __init__(self, controller: Controller, rate: float = 30.0, host: str = LOCALHOST, port: int | None = None):
        self.server = ViewerServer(host=host, port=port)
        try:
            self.viewer = _connect(self.server)
            self.scene = RobotScene(controller, self.viewer)
        except BaseException:
            self.server.close()
            raise
        self.controller = controller
        self.period = 1.0 / rate
        self._latest: tuple[np.ndarray, np.ndarray | None] | None = None
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._error: BaseException | None = None
        self.frames_drawn = 0
        self._thread = threading.Thread(target=self._draw_loop, daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        return self.server.web_url

    def update(self, q: np.ndarray, active: tuple[int, ...] | None = None) -> None:
        """Hand over the latest configuration (nq,); returns at once.

        Args:
            q: Configuration, rad or m.
            active: Saturated rows (``SNSResult.active``): their control points turn red.

        Raises:
            InputError: ``q`` has the wrong shape.
            RuntimeError: The drawing thread has failed (the cause is chained).
        """
        if self._error is not None:
            raise RuntimeError("the live viewer stopped drawing") from self._error
        q = np.array(q, dtype=float)
        if q.shape != (self.controller.model.nq,):
            raise InputError("q", f"expected shape ({self.controller.model.nq},), got {q.shape}")
        saturated = None
        if active is not None:
            rows = np.zeros(len(self.controller.row_names), dtype=bool)
            rows[list(active)] = True
            saturated = _saturated_points(self.controller, rows)
        with self._lock:
            self._latest = (q, saturated)

    def _draw_loop(self) -> None:
        try:
            while not self._stop.is_set():
                with self._lock:
                    latest, self._latest = self._latest, None
                if latest is not None:
                    self.scene.show(latest[0], saturated=latest[1])
                    self.frames_drawn += 1
                self._stop.wait(self.period)
        except BaseException as error:  # surfaced by update() and close()
            self._error = error

    def close(self) -> None:
        """Stop drawing and the server; re-raises a failure of the drawing thread."""
        self._stop.set()
        self._thread.join(timeout=5)
        _disconnect(self.viewer)
        self.server.close()
        if self._error is not None:
            raise RuntimeError("the live viewer stopped drawing") from self._error

    def __enter__(self) -> LiveViewer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def serve_trajectory(
    controller: Controller, trajectory: Trajectory, host: str = LOCALHOST, port: int | None = None
) -> ViewerServer:
    """Start a server with the trajectory's animation loaded; the caller closes it."""
    server = ViewerServer(host=host, port=port)
    try:
        viewer = _connect(server)
        try:
            build_animation(RobotScene(controller, viewer, animated=True), trajectory)
        finally:
            _disconnect(viewer)
    except BaseException:
        server.close()
        raise
    return server


def _connect(server: ViewerServer) -> meshcat.Visualizer:
    """A client of ``server`` with one ZeroMQ socket.

    meshcat's own ``ViewerWindow.__init__`` opens a socket, asks for the URL
    (which we already know), opens a second one and leaks the first, and
    prints a greeting; this sets the same attributes without doing so.
    """
    window = ViewerWindow.__new__(ViewerWindow)
    window.server_proc, window.zmq_url, window.web_url = None, server.zmq_url, server.web_url
    window.connect_zmq()
    return meshcat.Visualizer(window=window)


def _disconnect(viewer: meshcat.Visualizer) -> None:
    """Close the client's socket (meshcat 0.3's ``Visualizer.close`` does not)."""
    viewer.window.zmq_socket.close(linger=0)
