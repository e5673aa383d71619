"""Graph test: the operator's console in a headless browser (Debian's Chromium driven by
Playwright) over the real graph (bridge lock-stepped, perception, the scene graph monitor, the
policy runner, the planner and the console node, each its own process started by `svip
launch`). The page loads, the 3D view shows the cell with the label colours of the cloud, the
goal is checked as it is typed, Plan and Execute through the buttons reach "succeeded" (a
second tab, its goal the one run, follows the run to its end and its steps done), and Stop
cancels a running plan and holds the arms: the console's hold reaches the bridge and the
joints stop changing. The planner and the bridge SIGKILLed during a run: the page says both
are lost and the run failed, refuses Plan, Reset and Stop's hold, and says both are up once the
launcher has restarted them."""

from __future__ import annotations

import io
import os
import re
import secrets
import signal
import time

import numpy as np
import pytest
import yaml
from conftest import Inbox, launched, wait_for
from PIL import Image
from sensor_msgs.msg import JointState, PointCloud2
from trajectory_msgs.msg import JointTrajectory

from svip.config import load_yaml
from svip.console.browser import console_page, field, open_tab, panel_box, status_text
from svip.console.settings import ConsoleSettings
from svip_msgs.msg import SceneGraph, SceneGraphNode
from svip_ros import conversions as conv
from svip_ros.qos import COMMAND, LATCHED, RELIABLE, SENSOR

# a headless browser with two tabs drawing in software on 2 loaded cores (231 s with one)
pytestmark = [pytest.mark.graph, pytest.mark.timeout(480)]

# No node may ask the simulator: the referee's service under a name none of them knows.
REFEREE = f"referee_{secrets.token_hex(4)}/judge_trial"


# The planner runs its learned models in process (planner.yaml's learned_models): the
# services' nodes would only add load.
UNUSED = ("switching_conditions", "feasibility")


def console_graph_yaml() -> str:
    """config/graphs/cell.yaml, the bridge lock-stepped (and its referee renamed), the
    learned services left out, with the console on a free port."""
    graph = load_yaml("graphs/cell.yaml")
    graph["graph"]["name"] = "console-test"
    graph["nodes"] = [n for n in graph["nodes"] if n["name"] not in UNUSED]
    for node in graph["nodes"]:
        if node["name"] == "sim_bridge":
            node["parameters"] = {
                "mode": "lockstep", "on_limit": "clip", "referee_service": REFEREE,
            }  # fmt: skip
    graph["nodes"].append(
        {"name": "console", "module": "svip_planner.console_node",
         "params": "nodes/console.yaml", "parameters": {"port": 0}}
    )  # fmt: skip
    return yaml.safe_dump(graph, sort_keys=False)


# Smaller than a screenshot's: a browser without a GPU draws every frame on the CPU.
VIEWPORT = {"width": 960, "height": 600}
SECOND_TAB = {"width": 640, "height": 400}
# A pick: two planned motions, seconds to plan and run lock-stepped.
PICK = "(not (HandEmpty left))"
# The insertion and the socket held: four motions, each confirmed by the monitor, then the
# learned policy. Stop must come before its end: with four motions alone (both arms pick) the
# lock-stepped plan ended 10 ms before a clean-clone run's Stop (the page showed "executing"
# 5 s after Execute).
LONG_RUN = "(and (DoneBiOp insert) (not (HandEmpty left)))"


@pytest.fixture(scope="module")
def console_graph(tmp_path_factory):
    with launched(console_graph_yaml(), tmp_path_factory.mktemp("graph")) as graph:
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


def press(page, button: str) -> None:
    """Click a panel button at once: Playwright's click first waits for the page to be still
    for two frames, which a browser drawing in software on a loaded machine makes seconds."""
    page.get_by_role("button", name=button).dispatch_event("click")
    print(f"{time.monotonic():.1f} pressed {button}")


def canvas_pixels(page) -> np.ndarray:
    """The 3D view as an (H, W, 3) uint8 array, left of the panel that floats over it (its
    buttons are blue) and inside the corners (the axes gizmo is red, green and blue): a page
    screenshot cut to the canvas (an element's screenshot first waits for it to be still, see
    press)."""
    box = page.locator("canvas").first.bounding_box()
    pixels = np.asarray(Image.open(io.BytesIO(page.screenshot(clip=box))))[..., :3]
    height, width = pixels.shape[:2]
    panel = panel_box(page)
    right = width if panel is None else max(round(panel[0] - box["x"]), 1)
    return pixels[height // 10 : height * 9 // 10, width // 10 : right]


def near(pixels: np.ndarray, colour: tuple[int, int, int], tolerance: int = 40) -> int:
    """How many pixels lie within `tolerance` of `colour` in every channel."""
    return int(np.all(np.abs(pixels.astype(int) - np.array(colour)) <= tolerance, axis=-1).sum())


def test_console_drives_the_graph_from_the_browser(console_graph, ros_node):
    settings = ConsoleSettings.load()
    joints = Inbox(ros_node, JointState, "joint_states", RELIABLE)
    holds = Inbox(ros_node, JointTrajectory, "left/joint_trajectory", COMMAND)
    url = page_url(console_graph)
    with console_page(url, timeout_s=90, viewport=VIEWPORT) as page:
        started = time.monotonic()
        wait_status(page, "graph", lambda t: t.startswith("graph: G"), 90, "a scene graph")
        print(f"page up after {time.monotonic() - started:.1f} s")
        assert status_text(page, "run") == "run: idle"

        # the 3D view: the table and arms, and the cloud in its label colours (peg, socket)
        def coloured() -> list[np.ndarray]:
            pixels = canvas_pixels(page)
            peg = near(pixels, settings.label_colours["peg"])
            socket = near(pixels, settings.label_colours["socket"])
            print(f"{time.monotonic() - started:.1f} s: {peg} peg and {socket} socket pixels")
            return [pixels] if peg > 20 and socket > 20 else []

        (pixels,) = wait_for(coloured, 60, "the peg's and the socket's points on the canvas")
        print(f"the scene drawn after {time.monotonic() - started:.1f} s")
        assert pixels.shape[0] > 200 and pixels.std() > 20  # a scene, not a blank canvas
        assert len(np.unique(pixels.reshape(-1, 3) // 16, axis=0)) > 30

        # bad messages are logged and dropped: the console keeps drawing
        cloud_pub = ros_node.create_publisher(PointCloud2, "perception/points", SENSOR)
        graph_pub = ros_node.create_publisher(SceneGraph, "scene_graph", LATCHED)
        wait_for(lambda: cloud_pub.get_subscription_count() > 0, 30, "the console's cloud reader")
        log = console_graph.node_log
        bad_cloud = conv.cloud(np.zeros((4, 3)), None, conv.header(0.0, "map"))
        bad_graph = SceneGraph(nodes=[SceneGraphNode(name="peg", kind=7)])

        def rejected() -> bool:
            # published until the console has logged both: the first may go out before its
            # reader has matched the test's writer
            cloud_pub.publish(bad_cloud)
            graph_pub.publish(bad_graph)
            text = log("console")
            return "perception/points: rejected" in text and "scene_graph: rejected" in text

        wait_for(rejected, 30, "the console's rejections of the bad messages", interval=0.2)
        assert "'map'" in log("console") and "unknown kind 7" in log("console")
        # and it keeps serving: what follows runs through it

        # the goal is checked as it is typed: every unknown predicate and object named
        goal = field(page, "Goal")
        goal.fill("(and (Levitate peg) (On peg moon))")
        text = wait_status(page, "goal-check", lambda t: "Levitate" in t, 20, "the goal check")
        assert "'moon'" in text
        goal.fill(PICK)
        # the check's text is the server's copy of the goal: viser sends a field's value
        # throttled, apart from clicks, so a button must wait for it (see test_console_replay)
        wait_status(page, "goal-check", lambda t: "ok: 1 literal" in t, 20, "the goal accepted")

        # Plan shows the plan's steps; Execute runs it until the planner reports success
        press(page, "Plan")
        wait_status(page, "run", lambda t: t == "run: planned", 60, "the plan")
        assert page.get_by_text("pick(left,socket)").count() >= 1

        # a second tab on the console: judged once it shows an update made after its load
        # (svip.console.browser.open_tab: its first frames may take a minute), it follows the
        # run the first starts. The goal typed there is the one the first runs
        other = open_tab(page.context, url, 90, SECOND_TAB)
        opened = time.monotonic()
        field(other, "Goal").fill("(Levitate peg)")
        wait_status(other, "goal-check", lambda t: "Levitate" in t, 90, "the second tab current")
        print(f"the second tab current {time.monotonic() - opened:.1f} s after its load")
        field(other, "Goal").fill(PICK)
        wait_status(other, "goal-check", lambda t: "ok: 1 literal" in t, 30, "the goal again")
        press(page, "Execute")
        wait_status(page, "run", lambda t: t in ("run: succeeded", "run: failed"), 90, "the end")
        assert status_text(page, "run") == "run: succeeded", status_text(page, "message")
        ended = time.monotonic()
        print(f"plan and execute through the page: {ended - started:.1f} s")
        wait_status(other, "run", lambda t: t == "run: succeeded", 60, "the end in the tab")
        print(f"the second tab showed the run's end {time.monotonic() - ended:.1f} s later")
        assert status_text(other, "message") == "succeeded: goal reached"
        assert other.get_by_text("pick(left,socket)").count() >= 1
        assert other.get_by_text("done", exact=True).count() >= 2  # the plan's steps, done
        assert other.get_by_text("pending", exact=True).count() == 0
        other.close()

        # Stop during a run: the plan is cancelled and both arms are held where they are
        press(page, "Reset cell")
        wait_status(page, "message", lambda t: t.startswith("reset to id"), 30, "the reset")
        print(f"reset after {time.monotonic() - started:.1f} s")
        goal.fill(LONG_RUN)
        wait_status(page, "goal-check", lambda t: "ok: 2 literals" in t, 20, "the new goal")
        press(page, "Execute")
        wait_status(page, "run", lambda t: t == "run: executing", 60, "a running step")
        holds.clear()
        press(page, "Stop")
        wait_status(page, "message", lambda t: t.startswith("stopped: the arms"), 60, "the hold")
        assert status_text(page, "run") == "run: stopped"
        unfinished = sum(page.get_by_text(s, exact=True).count() for s in ("failed", "pending"))
        assert unfinished >= 1  # the plan's steps did not all run
        hold = wait_for(holds.latest, 10, "the console's hold on the bridge's trajectory topic")
        assert len(hold.points) >= 2
        seen = len(joints.all())
        wait_for(lambda: len(joints.all()) >= seen + 5, 20, "joint states after the stop")
        after = [conv.from_joint_state(m, conv.JOINT_NAMES) for m in joints.all()[seen:]]
        drift = np.abs(np.array(after) - after[0]).max()
        assert drift < 1e-3, f"the arms moved {drift:.4f} rad after the stop"
        held = after[0][:6]
        assert np.allclose([p for p in hold.points[-1].positions[:6]], held, atol=1e-2)
        print(f"stop after {time.monotonic() - started:.1f} s")

        # the planner and the bridge SIGKILLed during a run: both lost on the page, the run
        # failed, Plan, Reset and Stop's hold refused, then both up again once the launcher has
        # restarted them
        assert status_text(page, "nodes") == "nodes: planner up, sim_bridge up"
        press(page, "Reset cell")  # from where the stop left the cell, plans take long
        wait_status(page, "message", lambda t: t.startswith("reset to id"), 30, "the reset")
        press(page, "Execute")
        wait_status(page, "run", lambda t: t == "run: executing", 60, "a running step")
        pids = {name: console_graph.pid(name) for name in ("planner", "sim_bridge")}
        for pid in pids.values():
            os.kill(pid, signal.SIGKILL)
        killed = time.monotonic()
        both_lost = re.compile(r"planner lost since .*, sim_bridge lost since ")
        wait_status(page, "nodes", both_lost.search, 10, "the planner and the bridge lost")
        print(f"both lost on the page {time.monotonic() - killed:.1f} s after their deaths")
        wait_status(page, "run", lambda t: t == "run: failed", 5, "the run ended")
        assert "the planner was lost during the run" in status_text(page, "message")
        for button, refusal in (
            ("Plan", "plan: the planner is lost"),
            ("Reset cell", "reset: the sim_bridge is lost"),
            ("Stop", "stop: nothing holds the arms: the sim_bridge is lost"),
        ):
            press(page, button)
            wait_status(page, "message", lambda t, r=refusal: r in t, 10, f"{button} refused")
        up = "nodes: planner up, sim_bridge up"
        wait_status(page, "nodes", lambda t: t == up, 120, "the planner and the bridge back")
        for name, pid in pids.items():  # the launcher restarted them
            assert console_graph.pid(name) not in (None, pid), name
        print(f"both up again {time.monotonic() - killed:.1f} s after their deaths")
        print(f"console test: {time.monotonic() - started:.1f} s")
