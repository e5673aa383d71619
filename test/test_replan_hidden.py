"""An object hidden from the top camera when a replan starts (a failed insertion left the
socket on the table under the left arm): the executive moves the arms out of the view, one at a
time, and plans with the object seen again (the plan had no socket to pick: "(DoneBiOp insert)
can never hold")."""

from __future__ import annotations

import numpy as np
from test_replan_scene import planner  # noqa: F401  (the planner on the session's demos)
from test_streams import models  # noqa: F401

from svip.action_layout import ARM_JOINTS
from svip.cell.bridge import CellBridge
from svip.cell.cell_config import cell_config
from svip.cell.setups import ObjectPose
from svip.execution.cell import InProcessCell
from svip.execution.executive import Executive

# where xy-ood seed 26's failed insertion left the socket and the left arm
SOCKET_XY = (-0.359, 0.349)
LEFT_ARM = [-0.264, -0.238, 0.59, 0.034, 1.396, -0.369]


def test_an_object_hidden_under_an_arm_is_looked_for_before_planning(planner) -> None:  # noqa: F811
    bridge = CellBridge("id", 0, on_limit="clip")
    try:
        cell = InProcessCell(bridge)
        events: list[str] = []
        executive = Executive(planner, cell, {}, on_event=events.append)
        bridge.cell._place_object("socket", ObjectPose(*SOCKET_XY))
        for _ in range(10):
            bridge.step()
        assert "socket" in executive.observe().objects  # seen on the table: its height known
        target = bridge.cell.command.copy()
        target[ARM_JOINTS["left"]] = LEFT_ARM
        for _ in range(150):  # the arm goes over it
            bridge.submit_action(target)
            bridge.step()
        hidden = executive.observe()
        assert "socket" not in hidden.objects
        scene = executive._look_for_hidden(hidden)
        assert "socket" in scene.objects
        assert np.allclose(scene.q[ARM_JOINTS["left"]], cell_config().start_arm, atol=0.02)
        assert any("socket not seen" in e for e in events), events
        assert planner.plan(scene, "(DoneBiOp insert)", time_limit=60).solved
    finally:
        bridge.close()
