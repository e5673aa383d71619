"""What a demonstration bag holds: its topics' message types and its metadata keys."""

from __future__ import annotations

BAG_FORMAT = "svip-episode/1"
# A recording in progress lives in `<name>.part/` next to its final path.
PART_SUFFIX = ".part"
# Topic keys of config/recording.yaml and their message types.
TOPIC_TYPES = {
    "clock": "rosgraph_msgs/msg/Clock",
    "joint_states": "sensor_msgs/msg/JointState",
    "command": "std_msgs/msg/Float64MultiArray",
    "reward": "std_msgs/msg/Float64",
    "objects": "svip_msgs/msg/DetectedObjects",
    "grippers": "svip_msgs/msg/GripperStates",
    "depth": "sensor_msgs/msg/Image",
    "labels": "sensor_msgs/msg/Image",
    "camera_info": "sensor_msgs/msg/CameraInfo",
    "tf_static": "tf2_msgs/msg/TFMessage",
    "cloud": "sensor_msgs/msg/PointCloud2",
}
# One message per control step on each of these.
STEP_TOPICS = ("clock", "joint_states", "command", "reward", "objects", "grippers")
# One message per camera frame on each of these.
CAMERA_TOPICS = ("depth", "labels", "camera_info")
# Custom-data keys of the bag's metadata.yaml.
META_KEYS = {
    "format": "svip.format",
    "setup": "svip.setup",
    "seed": "svip.seed",
    "success": "svip.success",
    "steps": "svip.steps",
    "depth_scale": "svip.depth_scale",
    "label_names": "svip.label_names",
    "extra": "svip.extra",
    "topics": "svip.topics",
}
