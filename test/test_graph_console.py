"""Graph test: the operator's console in a headless browser (Debian's Chromium driven by
Playwright) over the real graph (bridge lock-stepped, perception, the scene graph monitor, the
policy runner, the planner and the console node, each its own process started by `svip
launch`). The page loads, the 3D view shows the cell with the label colours of the cloud, the
goal is checked as it is typed, Plan and Execute through the buttons reach "succeeded", and
Stop cancels a running plan and holds the arms: the console's hold reaches the bridge and the
joints stop changing."""

from __future__ import annotations

import io
import re
import secrets
import time

import numpy as np
import pytest
from conftest import Inbox, launched, wait_for
from PIL import Image
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from svip.console.browser import console_page, field, status_text
from svip.console.settings import ConsoleSettings
from svip_ros import conversions as conv
from svip_ros.qos import COMMAND, RELIABLE

pytestmark = pytest.mark.graph

# No node may ask the simulator: the referee's service under a name none of them knows.
REFEREE = f"referee_{secrets.token_hex(4)}/judge_trial"
GRAPH = f"""
graph: {{name: console-test}}
nodes:
  - name: sim_bridge
    module: svip_sim_bridge.bridge_node
    params: nodes/sim_bridge.yaml
    parameters: {{mode: lockstep, on_limit: clip, setup: id, seed: 0,
                  referee_service: {REFEREE}}}
  - name: perception
    module: svip_perception.perception_node
    params: nodes/perception.yaml
  - name: scene_graph_monitor
    module: svip_perception.scene_graph_monitor
    params: nodes/scene_graph_monitor.yaml
  - name: policy_runner
    module: svip_policy.policy_runner
    params: nodes/policy_runner.yaml
  - name: planner
    module: svip_planner.planner_node
    params: nodes/planner.yaml
  - name: console
    module: svip_planner.console_node
    params: nodes/console.yaml
    parameters: {{port: 0}}
"""
# A pick: two planned motions, seconds to plan and run lock-stepped.
PICK = "(not (HandEmpty left))"


@pytest.fixture(scope="module")
def console_graph(tmp_path_factory):
    with launched(GRAPH, tmp_path_factory.mktemp("graph")) as graph:
        yield graph


def page_url(graph) -> str:
    """The console's address, as its node logs it (it serves on a free port)."""
    found = wait_for(
        lambda: re.search(r"console at (http://\S+/)", graph.node_log("console")),
        90,
        "the console's address in its log",
    )
    return found.group(1)


def wait_status(page, key: str, accept, timeout: float, what: str) -> str:
    return wait_for(
        lambda: (lambda text: text if accept(text) else None)(status_text(page, key)),
        timeout,
        f"{what} (last: {status_text(page, key)!r})",
        interval=0.1,
    )


def canvas_pixels(page) -> np.ndarray:
    """The 3D view as an (H, W, 3) uint8 array."""
    return np.asarray(Image.open(io.BytesIO(page.locator("canvas").first.screenshot())))[..., :3]


def near(pixels: np.ndarray, colour: tuple[int, int, int], tolerance: int = 40) -> int:
    """How many pixels lie within `tolerance` of `colour` in every channel."""
    return int(np.all(np.abs(pixels.astype(int) - np.array(colour)) <= tolerance, axis=-1).sum())


def test_console_drives_the_graph_from_the_browser(console_graph, ros_node):
    settings = ConsoleSettings.load()
    joints = Inbox(ros_node, JointState, "joint_states", RELIABLE)
    holds = Inbox(ros_node, JointTrajectory, "left/joint_trajectory", COMMAND)
    url = page_url(console_graph)
    with console_page(url, timeout_s=90) as page:
        started = time.monotonic()
        wait_status(page, "graph", lambda t: t.startswith("graph: G"), 90, "a scene graph")
        print(f"page up after {time.monotonic() - started:.1f} s")
        assert status_text(page, "run") == "run: idle"

        # the 3D view: the table and arms, and the cloud in its label colours (peg, socket)
        def coloured() -> list[np.ndarray]:
            pixels = canvas_pixels(page)
            peg = near(pixels, settings.label_colours["peg"])
            socket = near(pixels, settings.label_colours["socket"])
            return [pixels] if peg > 20 and socket > 20 else []

        (pixels,) = wait_for(coloured, 60, "the peg's and the socket's points on the canvas")
        print(f"the scene drawn after {time.monotonic() - started:.1f} s")
        assert pixels.shape[0] > 200 and pixels.std() > 20  # a scene, not a blank canvas
        assert len(np.unique(pixels.reshape(-1, 3) // 16, axis=0)) > 30

        # the goal is checked as it is typed: every unknown predicate and object named
        goal = field(page, "Goal")
        goal.fill("(and (Levitate peg) (On peg moon))")
        text = wait_status(page, "goal-check", lambda t: "Levitate" in t, 20, "the goal check")
        assert "'moon'" in text
        goal.fill(PICK)
        wait_status(page, "goal-check", lambda t: "ok" in t, 20, "the goal accepted")

        # Plan shows the plan's steps; Execute runs it until the planner reports success
        page.get_by_role("button", name="Plan").click()
        wait_status(page, "run", lambda t: t == "run: planned", 60, "the plan")
        assert page.get_by_text("pick(left,socket)").count() >= 1
        page.get_by_role("button", name="Execute").click()
        wait_status(page, "run", lambda t: t in ("run: succeeded", "run: failed"), 90, "the end")
        assert status_text(page, "run") == "run: succeeded", status_text(page, "message")
        print(f"plan and execute through the page: {time.monotonic() - started:.1f} s")

        # Stop during a run: the plan is cancelled and both arms are held where they are
        page.get_by_role("button", name="Reset cell").click()
        wait_status(page, "message", lambda t: t.startswith("reset to id"), 30, "the reset")
        goal.fill("(DoneBiOp insert)")
        page.get_by_role("button", name="Execute").click()
        wait_status(page, "run", lambda t: t == "run: executing", 60, "a running step")
        holds.clear()
        page.get_by_role("button", name="Stop").click()
        wait_status(page, "message", lambda t: t.startswith("stopped: the arms"), 60, "the hold")
        assert status_text(page, "run") == "run: stopped"
        hold = wait_for(holds.latest, 10, "the console's hold on the bridge's trajectory topic")
        assert len(hold.points) >= 2
        seen = len(joints.all())
        wait_for(lambda: len(joints.all()) >= seen + 5, 20, "joint states after the stop")
        after = [conv.from_joint_state(m, conv.JOINT_NAMES) for m in joints.all()[seen:]]
        drift = np.abs(np.array(after) - after[0]).max()
        assert drift < 1e-3, f"the arms moved {drift:.4f} rad after the stop"
        held = after[0][:6]
        assert np.allclose([p for p in hold.points[-1].positions[:6]], held, atol=1e-2)
        print(f"console test: {time.monotonic() - started:.1f} s")
