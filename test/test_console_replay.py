"""The console's bag replay: a recorded episode (a bag of `svip demos`) by time, in the core and
through the page in a headless browser (no ROS graph: `svip console --bag` serves it alone)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import wait_for
from recorded_demos import record_demos

from svip.bags import BagError
from svip.cell.objects import object_registry
from svip.console.browser import console_page, field, status_text
from svip.console.page import ConsolePage, PageOptions
from svip.console.replay import EpisodeReplay
from svip.console.scene_view import LabelPalette
from svip.console.settings import ConsoleSettings
from svip.scene_graph.graph import AT_GRASP


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    demos = record_demos(tmp_path_factory.getbasetemp(), 2)
    return sorted(p for p in demos.iterdir() if (p / "metadata.yaml").is_file())[0]


def test_replay_gives_the_episode_and_its_scene_graph_at_each_time(bag):
    replay = EpisodeReplay.open(bag)
    assert replay.start < replay.end and 0 < replay.step_s < 0.1
    first, last = replay.at(replay.start), replay.at(replay.end)
    assert first.step == 0 and last.step == replay.episode.num_steps - 1
    assert replay.at(replay.start - 5).step == 0 and replay.at(replay.end + 5).step == last.step
    assert first.event == 0 and last.event == len(replay.sequence.events) - 1 > 0
    assert not first.graph.edges_of(AT_GRASP) and last.graph.edges_of(AT_GRASP)
    assert set(first.objects) == {"peg", "socket"} and first.cloud is not None
    assert np.array_equal(last.joints, replay.episode.qpos[-1])
    middle = replay.at((replay.start + replay.end) / 2)
    assert set(middle.objects) == {"peg", "socket"}  # seen last at the latest camera frame
    with pytest.raises(BagError, match="not a rosbag2"):
        EpisodeReplay.open(bag.parent / "index.json")


def fill(page: ConsolePage, browser, label: str, text: str) -> None:
    """Type into a panel field and wait until the server holds the text: viser's client sends
    a field's value throttled, apart from clicks, so a click sent at once may reach the server
    before the value it depends on (on a loaded machine, many seconds before)."""
    field(browser, label).fill(text)
    wait_for(lambda: page.bag_path.value == text, 30, f"the server's copy of {label!r}")


def test_the_page_scrubs_through_the_episode(bag):
    settings = ConsoleSettings.load()
    palette = LabelPalette(settings.label_colours, settings.other_colour, object_registry())
    page = ConsolePage(settings, PageOptions((), "", port=0, bag=str(bag)), palette, None)
    try:
        with console_page(page.url, viewport={"width": 960, "height": 600}) as browser:
            fill(page, browser, "Bag", str(bag.parent / "nothing-here"))
            browser.get_by_role("button", name="Open bag").dispatch_event("click")
            wait_for(lambda: "does not exist" in status_text(browser, "message"), 30, "the error")
            fill(page, browser, "Bag", str(bag))
            browser.get_by_role("button", name="Open bag").dispatch_event("click")
            wait_for(lambda: status_text(browser, "replay").startswith("replay: "), 60, "replay")
            assert " G0 of " in status_text(browser, "replay")
            assert "AtGrasp" not in browser.locator("body").inner_text()
            replay = page.replay
            time_box = field(browser, "Time (s)")
            time_box.fill(f"{replay.end:.2f}")
            time_box.press("Enter")
            last = len(replay.sequence.events) - 1
            wait_for(
                lambda: f" G{last} of " in status_text(browser, "replay"), 30, "the last graph"
            )
            assert "AtGrasp(left, socket)" in browser.locator("body").inner_text()
    finally:
        page.close()
