"""The simulated ALOHA cell: tasks, scene, setups, 50 Hz environment, kinematics."""

from svip.cell.env import Cell, CommandRejected, InsertionCell, ObjectState
from svip.cell.scene import SceneVariant, build_model
from svip.cell.setups import SETUP_NAMES, ObjectPose, Setup, sample_setup

__all__ = [
    "SETUP_NAMES",
    "Cell",
    "CommandRejected",
    "InsertionCell",
    "ObjectPose",
    "ObjectState",
    "SceneVariant",
    "Setup",
    "build_model",
    "sample_setup",
]
