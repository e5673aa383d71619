"""The console page: a viser server (a 3D scene and GUI widgets in the browser, served from this
process on a local port) that draws what the console is given and calls the controls.

The 3D view: the table, the arms (the cell's meshes posed by forward kinematics), the cloud
coloured by label, each perceived object's box, frame and name, the gripper centres, and the
planned paths of the gripper centres. The panel: the run's status, the cell's reset (setup and
seed), the goal (checked as it is typed), Plan, Execute and Stop, the plan's steps with their
statuses, the current scene graph (the picture `svip graph` draws, and its edges), and, with a
bag open, a time slider over the episode.

Every `show_*` may be called from any thread (viser queues what it sends); the controls are
called on worker threads, Stop on one of its own so that it never waits behind a plan."""

from __future__ import annotations

import html
import threading
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import viser

from svip.bags import BagError
from svip.bags.episode import ObjectSample
from svip.console.arm_model import ArmModel
from svip.console.goal_check import GoalCheck
from svip.console.graph_view import graph_lines, graph_picture
from svip.console.plan_progress import PlanProgress
from svip.console.replay import EpisodeReplay
from svip.console.scene_view import BoxView, LabelPalette, path_segments, thinned_cloud
from svip.console.settings import ConsoleSettings
from svip.scene_graph.graph import SceneGraph
from svip.scene_graph.sequence import SegmentationError

# The view the page opens with: from in front of the table and above it, toward the arms'
# middle a little to the right, so that the cell lies left of the panel over the view's right.
CAMERA_POSITION = (0.15, -0.4, 0.85)
CAMERA_LOOK_AT = (0.15, 0.5, 0.0)
GRIPPER_RADIUS_M = 0.012
SKILL_START_RADIUS_M = 0.025
SKILL_START_COLOUR = (20, 160, 80)
# Shadows would double the cost of every frame, which a browser without a GPU (software WebGL)
# pays on the CPU the graph runs on.
NO_SHADOWS = {"cast_shadow": False, "receive_shadow": False}
FRAME_AXES_M = 0.05
# A perceived box or gripper centre that moved less than this (m; a box's size too) is not
# redrawn: perception's jitter would otherwise redraw every object at every frame.
SAME_M = 1e-3
# The panel's status lines carry these data attributes, for people's scripts and the tests.
STATUS_KEYS = ("run", "nodes", "goal-check", "message", "scene", "graph", "replay")


class Controls(Protocol):
    """What the page's buttons do: the console node implements it over the graph."""

    def reset(self, setup: str, seed: int) -> None: ...

    def plan(self, goal: str) -> None: ...

    def execute(self, goal: str) -> None: ...

    def stop(self) -> None: ...

    def check_goal(self, text: str) -> GoalCheck: ...


@dataclass(frozen=True)
class PageOptions:
    """What the page offers besides the settings: the setups of the reset and its default, the
    page's title, and a port other than the settings'."""

    setups: tuple[str, ...]
    setup: str
    seed: int = 0
    title: str = "SViP console"
    bag: str = ""  # the Replay folder's bag path at the start
    port: int | None = None  # None: the settings' port; 0: any free port


def _status_html(key: str, text: str) -> str:
    return f'<p data-svip="{key}" style="margin:2px 0">{html.escape(text)}</p>'


class ConsolePage:
    """Offers the console's page on `settings.host:port`: `show_*` draw the graph's state,
    `progress` is the plan shown; the buttons call `controls` (None: a replay page, no
    controls); `open_bag` replays a recorded episode. `close()` stops the server."""

    def __init__(
        self,
        settings: ConsoleSettings,
        options: PageOptions,
        palette: LabelPalette,
        controls: Controls | None,
        arms: ArmModel | None = None,
    ) -> None:
        self.settings, self.palette, self.controls = settings, palette, controls
        self.arms = arms or ArmModel()
        self.server = viser.ViserServer(
            host=settings.host,
            port=settings.port if options.port is None else options.port,
            label=options.title,
            verbose=False,
        )
        self.progress = PlanProgress()
        self._lock = threading.Lock()
        self._last_arms = 0.0
        self._shown_q: np.ndarray | None = None
        self._last_cloud = 0.0
        self._boxes: dict[str, tuple[BoxView, object]] = {}  # drawn: the view, its frame
        self._grippers: dict[str, tuple[np.ndarray, object]] = {}  # drawn: centre, sphere
        self._scene_counts: dict = {"points": (0, 0), "objects": 0}
        self._graph_structure: frozenset | None = None
        self._workers = ThreadPoolExecutor(1, thread_name_prefix="console-control")
        self._stopper = ThreadPoolExecutor(1, thread_name_prefix="console-stop")
        self._options = options
        self._build_scene()
        self._build_panel(options)

    @property
    def port(self) -> int:
        return int(self.server.get_port())

    @property
    def url(self) -> str:
        return f"http://{self.settings.host}:{self.port}/"

    # -- building -----------------------------------------------------------------------------
    def _build_scene(self) -> None:
        scene = self.server.scene
        scene.set_up_direction("+z")
        self.server.initial_camera.position = CAMERA_POSITION
        self.server.initial_camera.look_at = CAMERA_LOOK_AT
        scene.add_grid("/grid", width=2.0, height=2.0, cell_size=0.1, position=(0, 0.5, -0.031))
        table = self.arms.table
        if table is not None:
            scene.add_mesh_simple(
                "/cell/table", table.vertices, table.faces, color=table.colour, opacity=0.6,
                **NO_SHADOWS,
            )  # fmt: skip
        self._links = {
            link.name: scene.add_mesh_simple(
                f"/cell/arms/{link.name.replace('/', '_')}",
                link.vertices,
                link.faces,
                color=link.colour,
                **NO_SHADOWS,
            )
            for link in self.arms.links
        }

    def _build_panel(self, options: PageOptions) -> None:
        gui = self.server.gui
        gui.configure_theme(control_width="large")
        gui.add_markdown(f"**{options.title}**")
        self._status = {key: gui.add_html(_status_html(key, "")) for key in STATUS_KEYS}
        self._status_text: dict[str, str] = {}
        if self.controls is not None:
            self._build_controls()
        with gui.add_folder("Scene graph"):
            self.graph_image = gui.add_image(np.full((8, 8, 3), 255, np.uint8), label=None)
            self.graph_text = gui.add_markdown("no scene graph yet")
        self._build_replay(options)

    def _build_controls(self) -> None:
        gui, options = self.server.gui, self._options
        self._set_status("run", "run: idle")
        with gui.add_folder("Cell"):
            self.setup = gui.add_dropdown("Setup", options.setups, initial_value=options.setup)
            self.seed = gui.add_number("Seed", int(options.seed), min=0, step=1)
            self.reset_button = gui.add_button("Reset cell", icon=viser.Icon.REFRESH)
        with gui.add_folder("Goal"):
            self.goal = gui.add_text("Goal", "(DoneBiOp insert)")
            self.plan_button = gui.add_button("Plan", icon=viser.Icon.ROUTE)
            self.execute_button = gui.add_button(
                "Execute", color="green", icon=viser.Icon.PLAYER_PLAY
            )
            self.stop_button = gui.add_button("Stop", color="red", icon=viser.Icon.PLAYER_STOP)
        with gui.add_folder("Plan"):
            self.plan_table = gui.add_markdown(self.progress.markdown())
        controls = self.controls
        self.goal.on_update(lambda _event: self._check_goal())
        self.reset_button.on_click(lambda _e: self._run(self._reset))
        self.plan_button.on_click(lambda _e: self._run(lambda: controls.plan(self.goal.value)))
        self.execute_button.on_click(
            lambda _e: self._run(lambda: controls.execute(self.goal.value))
        )
        self.stop_button.on_click(lambda _e: self._stopper.submit(self._guarded, controls.stop))
        self._check_goal()

    def _build_replay(self, options: PageOptions) -> None:
        """The Replay folder: a bag's path, Open, and (once open) the episode's time slider."""
        gui = self.server.gui
        self.replay: EpisodeReplay | None = None
        self.replay_slider = None
        self.replay_folder = gui.add_folder("Replay", expand_by_default=self.controls is None)
        with self.replay_folder:
            self.bag_path = gui.add_text("Bag", options.bag)
            self.open_button = gui.add_button("Open bag", icon=viser.Icon.FOLDER_OPEN)
            if self.controls is not None:  # a live page: back to what the graph publishes
                self.live_button = gui.add_button("Back to live", icon=viser.Icon.PLAYER_PLAY)
                self.live_button.on_click(lambda _e: self.close_replay())
        self.open_button.on_click(lambda _e: self._run(lambda: self.open_bag(self.bag_path.value)))

    @property
    def replaying(self) -> bool:
        """Whether a bag is open: the live view is paused (the graph's messages not drawn)."""
        return self.replay is not None

    def close_replay(self) -> None:
        if self.replay_slider is not None:
            self.replay_slider.remove()
        self.replay, self.replay_slider = None, None
        self._set_status("replay", "")
        self.show_message("live")

    def open_bag(self, path: str) -> None:
        """Replay the episode of a bag: the view shows it at the slider's time."""
        self.show_message(f"opening {path}")
        try:
            replay = EpisodeReplay.open(path)
        except (BagError, SegmentationError, ValueError) as exc:
            self.show_message(f"replay: {exc}")
            return
        self.open_replay(replay)

    def open_replay(self, replay: EpisodeReplay) -> None:
        self.close_replay()
        self.replay = replay
        with self.replay_folder:
            self.replay_slider = self.server.gui.add_slider(
                "Time (s)", min=replay.start, max=replay.end, step=replay.step_s,
                initial_value=replay.start,
            )  # fmt: skip
        self.replay_slider.on_update(lambda _e: self.show_replay(float(self.replay_slider.value)))
        self.show_message(
            f"replaying {replay.name}: {replay.end - replay.start:.1f} s, "
            f"{len(replay.sequence.events)} scene graphs"
        )
        self.show_replay(replay.start)

    def show_replay(self, t: float) -> None:
        """The open episode at time t: arms, objects, grippers, cloud, scene graph."""
        replay = self.replay
        if replay is None:
            return
        frame = replay.at(t)
        self.show_joints(frame.joints, force=True)
        if frame.cloud is not None:
            self.show_cloud(*frame.cloud, force=True)
        self.show_objects(frame.objects)
        self.show_grippers(frame.grippers)
        count = len(replay.sequence.events)
        self.show_graph(frame.graph, frame.event, f"G{frame.event}   t = {frame.time:.2f} s")
        self._set_status(
            "replay",
            f"replay: {replay.name} t = {frame.time:.2f} s, G{frame.event} of {count}",
        )

    # -- controls -----------------------------------------------------------------------------
    def _reset(self) -> None:
        assert self.controls is not None
        self.controls.reset(str(self.setup.value), int(self.seed.value))

    def _run(self, action: Callable[[], None]) -> None:
        self._workers.submit(self._guarded, action)

    def _guarded(self, action: Callable[[], None]) -> None:
        try:
            action()
        except Exception as exc:  # a control's failure is the operator's to read, not a crash
            self.show_message(f"error: {type(exc).__name__}: {exc}")

    def _check_goal(self) -> None:
        if self.controls is None:
            return
        verdict = self.controls.check_goal(self.goal.value)
        self._set_status("goal-check", f"goal: {verdict.message}")

    def recheck_goal(self) -> None:
        """Check the goal text again (the objects seen changed)."""
        self._check_goal()

    def status(self, key: str) -> str:
        """The text of a status line (STATUS_KEYS)."""
        return self._status_text.get(key, "")

    def _set_status(self, key: str, text: str) -> None:
        self._status_text[key] = text
        self._status[key].content = _status_html(key, text)

    # -- what the graph says ------------------------------------------------------------------
    def show_message(self, text: str) -> None:
        self._set_status("message", text)

    def show_nodes(self, text: str) -> None:
        """The nodes the controls need, up or lost (the console node's watch)."""
        self._set_status("nodes", f"nodes: {text}")

    def show_progress(self) -> None:
        """Redraw the plan's table and the run's status from `progress`."""
        with self._lock:
            self.plan_table.content = self.progress.markdown()
            self._set_status("run", f"run: {self.progress.status}")
            self.show_message(self.progress.message)

    def show_joints(self, q: np.ndarray, force: bool = False) -> bool:
        """Pose the arms at joints q (14); at most every arms_period_s unless forced. True when
        drawn."""
        now = time.monotonic()
        q = np.asarray(q, dtype=float)
        if not force and (
            now - self._last_arms < self.settings.arms_period_s
            or (self._shown_q is not None and np.allclose(q, self._shown_q, rtol=0, atol=1e-6))
        ):
            return False  # each redraw costs the browser a frame: none for arms at rest
        self._last_arms, self._shown_q = now, q.copy()
        poses = self.arms.link_poses(q)
        with self.server.atomic():
            for name, (position, quaternion) in poses.items():
                handle = self._links[name]
                handle.position, handle.wxyz = position, quaternion
        return True

    def show_cloud(self, points: np.ndarray, labels: np.ndarray, force: bool = False) -> bool:
        """Draw the labelled cloud (world frame); at most every cloud_period_s unless forced."""
        now = time.monotonic()
        if not force and now - self._last_cloud < self.settings.cloud_period_s:
            return False
        self._last_cloud = now
        total = len(points)
        points, labels = thinned_cloud(points, labels, self.settings.max_points)
        self.server.scene.add_point_cloud(
            "/perception/cloud",
            points,
            self.palette.colours(labels),
            point_size=self.settings.point_size_m,
            point_shape="square",
            precision="float32",
        )
        self._scene_counts["points"] = (len(points), total)
        self._show_scene()
        return True

    def _show_scene(self) -> None:
        shown, total = self._scene_counts["points"]
        self._set_status(
            "scene", f"scene: {shown} of {total} points, {self._scene_counts['objects']} objects"
        )

    def show_objects(self, objects: dict[str, ObjectSample]) -> None:
        """Each perceived object's box (translucent), frame and name; the others removed. An
        object drawn before is moved (its frame's pose), drawn anew only when its box's size
        changed, and left alone when it lies still: a browser drawing in software applies the
        page's updates (the status lines too) only between frames, and nodes made anew at each
        perception frame made those frames seconds long (README, "The operator's console")."""
        scene = self.server.scene
        with self.server.atomic():
            for name, sample in objects.items():
                box = BoxView.of(name, sample)
                drawn = self._boxes.get(name)
                base = f"/perception/objects/{name}"
                if drawn is not None and np.allclose(
                    box.dimensions, drawn[0].dimensions, rtol=0, atol=SAME_M
                ):
                    if not drawn[0].same_pose(box, SAME_M):
                        frame = drawn[1]
                        frame.position, frame.wxyz = box.centre, box.quaternion
                        self._boxes[name] = (box, frame)
                    continue
                frame = scene.add_frame(
                    base, axes_length=FRAME_AXES_M, axes_radius=0.003,
                    position=box.centre, wxyz=box.quaternion,
                )  # fmt: skip
                scene.add_box(
                    f"{base}/box", color=self.palette.colour(name), dimensions=box.dimensions,
                    opacity=0.35, **NO_SHADOWS,
                )  # fmt: skip
                scene.add_label(f"{base}/name", name, position=(0.0, 0.0, box.dimensions[2]))
                self._boxes[name] = (box, frame)
            for name in set(self._boxes) - set(objects):
                scene.remove_by_name(f"/perception/objects/{name}")
                del self._boxes[name]
        self._scene_counts["objects"] = len(objects)
        self._show_scene()

    def show_grippers(self, centres: dict[str, np.ndarray]) -> None:
        """The perceived gripper centres p_H, each in its gripper's label colour (moved, not
        drawn anew, and left alone while still: see show_objects)."""
        with self.server.atomic():
            for name, centre in centres.items():
                centre = np.asarray(centre, float)
                drawn = self._grippers.get(name)
                if drawn is not None:
                    if np.abs(centre - drawn[0]).max() > SAME_M:
                        drawn[1].position = centre
                        self._grippers[name] = (centre, drawn[1])
                    continue
                sphere = self.server.scene.add_icosphere(
                    f"/perception/grippers/{name}",
                    radius=GRIPPER_RADIUS_M,
                    color=self.palette.colour(f"gripper_{name}"),
                    position=centre,
                    **NO_SHADOWS,
                )
                self._grippers[name] = (centre, sphere)

    def show_paths(self, paths: list[tuple[str, np.ndarray]]) -> None:
        """The planned paths of the gripper centres: (arm, (K, 3)) per motion; [] clears."""
        segments, colours = [], []
        for arm, path in paths:
            s = path_segments(path)
            segments.append(s)
            colour = np.array(self.settings.path_colours.get(arm, self.settings.other_colour))
            colours.append(np.broadcast_to(colour, (*s.shape[:2], 3)))
        if not segments or not sum(len(s) for s in segments):
            self.server.scene.remove_by_name("/plan/paths")
            return
        self.server.scene.add_line_segments(
            "/plan/paths",
            np.concatenate(segments),
            np.concatenate(colours).astype(np.uint8),
            thickness=3.0,
            thickness_units="screen",
        )

    def show_skill_starts(self, starts: list[tuple[str, np.ndarray]]) -> None:
        """The gripper centres where the plan's learned skills start (their sampled switching
        conditions), each a ring-like sphere with its name; [] clears."""
        scene = self.server.scene
        with self.server.atomic():
            scene.remove_by_name("/plan/skill_starts")
            for i, (name, centre) in enumerate(starts):
                base = f"/plan/skill_starts/{i}"
                scene.add_icosphere(
                    base, radius=SKILL_START_RADIUS_M, color=SKILL_START_COLOUR,
                    wireframe=True, position=np.asarray(centre, float), **NO_SHADOWS,
                )  # fmt: skip
                scene.add_label(f"{base}/name", name)

    def show_graph(self, graph: SceneGraph, sequence: int, title: str = "") -> None:
        """The scene graph: its picture when its structure changed, its edges as text."""
        structure = graph.structure() | {("node", n.name, n.kind) for n in graph.nodes}
        label = title or f"G{sequence}   t = {graph.stamp:.2f} s"
        if structure != self._graph_structure:
            self._graph_structure = structure
            self.graph_image.image = graph_picture(graph, label)
        lines = graph_lines(graph)
        self.graph_text.content = "\n".join(f"- {line}" for line in lines) or "no edges"
        summary = f"graph: G{sequence}, {len(lines)} edges, t = {graph.stamp:.2f} s"
        self._set_status("graph", summary)

    def close(self) -> None:
        self._workers.shutdown(wait=False, cancel_futures=True)
        self._stopper.shutdown(wait=False, cancel_futures=True)
        self.server.stop()
