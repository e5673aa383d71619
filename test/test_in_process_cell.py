"""The in-process cell's policy loop: a policy gets no step before every object it takes has
been seen once in the run (the arms hold their commands meanwhile), and nothing crashes when
the camera misses an object at a skill's start (an unsafe trial once crashed with "no cloud
of ['socket'] seen yet")."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from svip.cell.bridge import CellBridge
from svip.execution.cell import InProcessCell


class MissingAtFirst(InProcessCell):
    """The simulated cell whose camera misses `obj` in its first `frames` observations."""

    def __init__(self, bridge: CellBridge, obj: str, frames: int) -> None:
        super().__init__(bridge)
        self.obj, self.frames, self.seen = obj, frames, 0

    def observe(self):
        scene, perception = super().observe()
        self.seen += 1
        if self.seen <= self.frames:
            clouds = {n: c for n, c in perception.object_clouds.items() if n != self.obj}
            perception = replace(perception, object_clouds=clouds)
        return scene, perception


class RecordingPolicy:
    """Holds the arms where they are and records the clouds it was given."""

    def __init__(self, bridge: CellBridge) -> None:
        self.bridge = bridge
        self.calls: list[list[int]] = []

    def reset(self, seed=None) -> None:
        self.calls.clear()

    def step(self, proprio, clouds) -> np.ndarray:
        self.calls.append([len(c) for c in clouds])
        return self.bridge.cell.command.copy()


def test_a_policy_waits_for_every_object_before_its_first_step() -> None:
    bridge = CellBridge("id", 0, on_limit="clip")
    try:
        cell = MissingAtFirst(bridge, "socket", frames=2)
        cell.observe()  # the trial's first look (the executive plans from it)
        cell.seen = 0
        policy = RecordingPolicy(bridge)
        steps_before = cell.control_steps
        seen = cell.run_policy(policy, ("peg", "socket"), timeout_s=0.2, seed=0)
    finally:
        bridge.close()
    assert not seen  # no effect to watch: it runs to its deadline
    assert cell.control_steps - steps_before >= 10  # 0.2 s at 50 Hz, held steps included
    assert policy.calls and len(policy.calls) == 10 - 2  # no step while the socket was missed
    assert all(n > 0 for counts in policy.calls for n in counts)


def test_the_first_observation_looks_again_for_an_object_the_setup_places() -> None:
    """Held-out unsafe seed 630002 (a block reported before this test): the realistic
    segmenter loses the thin peg, far from the image's centre, in the first 6 of 7 frames of
    the still cell. The first observation then went on without it, and the plan had no peg."""
    from svip.cell.setups import setup_objects

    def first_scene(expected: tuple[str, ...]):
        bridge = CellBridge("unsafe", 630002, on_limit="clip", task="insertion")
        try:
            cell = InProcessCell(
                bridge, profile=bridge.perception.profiles["realistic"], seed=630002,
                expected=expected,
            )  # fmt: skip
            return cell.observe()[0]
        finally:
            bridge.close()

    assert setup_objects("unsafe", "insertion") == ("peg", "socket", "pole")
    assert "peg" not in first_scene(()).objects
    scene = first_scene(setup_objects("unsafe", "insertion"))
    assert {"peg", "socket", "pole"} <= set(scene.objects)
