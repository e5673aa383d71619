"""Teaching by teleoperation from the console's page (svip.console.teleop_panel): in headless
Chromium the Teleop folder's buttons and a typed key script drive the real MuJoCo cell's right
gripper down and close it, Save ends the episode, and the bag `svip teleop` would have written
reads back with those presses (no ROS graph: `svip console --teleop DIR` serves it alone)."""

from __future__ import annotations

import threading

import numpy as np
import pytest
from conftest import wait_for

from svip.action_layout import GRIPPER
from svip.bags import read_episode
from svip.cell.kinematics import gripper_poses
from svip.cell.objects import object_registry
from svip.console.browser import console_page, field, status_text
from svip.console.page import ConsolePage, PageOptions
from svip.console.scene_view import LabelPalette
from svip.console.settings import ConsoleSettings
from svip.console.teleop_panel import TeleopPanel
from svip.teleop.record import TeleopRecorder


@pytest.mark.timeout(900)  # a headless browser drawing in software on 2 loaded cores
def test_the_teleop_folder_drives_the_gripper_and_saves_the_episode(tmp_path) -> None:
    settings = ConsoleSettings.load()
    palette = LabelPalette(settings.label_colours, settings.other_colour, object_registry())
    page = ConsolePage(settings, PageOptions((), "", port=0), palette, None)
    recorder = TeleopRecorder("handoff")
    panel = TeleopPanel(page, recorder.settings.keys)
    step = recorder.settings.step_m
    done: dict = {}

    def record() -> None:
        try:
            done["episode"] = recorder.record(
                "id", 4, tmp_path / "episode_0004", panel.drive, keep_failed=True
            )
        except Exception as exc:  # the test's assertion below names it
            done["error"] = exc
        finally:
            recorder.close()  # the camera's GL context is this thread's

    worker = threading.Thread(target=record, daemon=True)
    worker.start()
    try:
        wait_for(lambda: panel.text.startswith("teleop: right arm at"), 300, "the session")
        with console_page(
            page.url, timeout_s=300, viewport={"width": 960, "height": 700}
        ) as browser:
            teleop = lambda: status_text(browser, "teleop")  # noqa: E731
            wait_for(lambda: teleop().startswith("teleop: right arm at"), 300, "the panel")
            for _ in range(2):
                browser.get_by_role("button", name="-z", exact=True).dispatch_event("click")
            wait_for(lambda: "2 presses" in teleop(), 300, "two presses")
            field(browser, "Keys").fill("f*2")
            wait_for(lambda: panel.script.value == "f*2", 300, "the server's copy of the keys")
            browser.get_by_role("button", name="Send keys").dispatch_event("click")
            # the script's presses first: viser runs click handlers on a pool, so a click sent
            # at once may be queued before them (a clean-clone run never saw five presses)
            wait_for(lambda: "4 presses" in teleop(), 300, "the script's two presses")
            browser.get_by_role("button", name="close", exact=True).dispatch_event("click")
            wait_for(lambda: "5 presses" in teleop(), 300, "five presses")
            assert "last: gripper close" in teleop() and "0 refused" in teleop()
            assert not status_text(browser, "scene").startswith("scene: 0 ")  # the cloud shown
            browser.get_by_role("button", name="Save episode").dispatch_event("click")
            worker.join(timeout=120)
    finally:
        panel.events.put("discard")  # ends a session the browser left running
        worker.join(timeout=60)
        page.close()
    assert "error" not in done, done.get("error")
    episode = done["episode"]
    assert episode.presses == 5 and episode.path is not None and not episode.success
    bag = read_episode(episode.path)
    assert bag.meta.extra["source"] == "teleop" and bag.meta.extra["presses"] == "5"
    first, last = gripper_poses(bag.commands[0]), gripper_poses(bag.commands[-1])
    drop = first["right"].position[2] - last["right"].position[2]
    first_tick = step / recorder.settings.ticks_per_press
    assert drop == pytest.approx(4 * step - first_tick, abs=2e-3)
    assert bag.commands[-1][GRIPPER["right"]] == 0.0
    assert np.all(np.isfinite(bag.qpos))
