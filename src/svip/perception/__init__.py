"""Perception as the real cell would have it: a depth camera's frames become labelled
world-frame point clouds, object centres p_O and gripper centres p_H.

Nothing here reads object poses from the simulator state; only rendered depth and segmentation,
the camera's intrinsics and its pose.
"""

from svip.perception.camera import CameraSettings, DepthCamera, Frame, camera_pose, intrinsics
from svip.perception.clouds import CloudParams, ObjectBox, Perception, backproject, perceive
from svip.perception.labels import Label, LabelPatterns, geom_label_table
from svip.perception.noise import NoiseParams, add_depth_noise, noisy_frame
from svip.perception.render import render_png, render_rgb
from svip.perception.settings import PerceptionConfig, load_perception_config

__all__ = [
    "CameraSettings",
    "CloudParams",
    "DepthCamera",
    "Frame",
    "Label",
    "LabelPatterns",
    "NoiseParams",
    "ObjectBox",
    "Perception",
    "PerceptionConfig",
    "add_depth_noise",
    "backproject",
    "camera_pose",
    "geom_label_table",
    "intrinsics",
    "load_perception_config",
    "noisy_frame",
    "perceive",
    "render_png",
    "render_rgb",
]
