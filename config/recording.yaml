# Recording of demonstration episodes as rosbag2 files (mcap storage), read by svip.bags.
storage:
  # mcap chunk compression: zstd or none.
  compression: zstd
  # Index file written next to the bags of a dataset.
  index_file: index.json

topics:
  clock: /clock
  joint_states: /joint_states
  command: /command
  reward: /reward
  objects: /perception/objects
  grippers: /perception/grippers
  depth: /top/depth/image_raw
  labels: /top/segmentation/image_raw
  camera_info: /top/depth/camera_info
  tf_static: /tf_static
  cloud: /perception/points

frames:
  world: world
  # The top camera's optical frame (z forward, x right, y down; REP 103), the child of `world`
  # in /tf_static: T_world_cam is its pose, as svip.perception.camera.camera_pose gives it.
  camera: top_camera_optical_frame

camera:
  # Frames recorded per second of simulated time (0: no camera frames).
  rate_hz: 10.0
  # Recorded resolution: the rendered frame is subsampled by an integer factor to this size.
  height: 120
  width: 160
  # Metres per depth unit: 16UC1 depth in millimetres. 0 marks a missing depth.
  depth_scale: 0.001
  # Segmentation labels: mono8 (labels 0..255) or 16UC1 (0..65535).
  label_encoding: mono8

cloud:
  # Segmented point clouds recorded per second (0: none).
  rate_hz: 2.0

# The 14 entries of /joint_states and /command (the ALOHA order of the 14-number action).
joint_names:
  - left_waist
  - left_shoulder
  - left_elbow
  - left_forearm_roll
  - left_wrist_angle
  - left_wrist_rotate
  - left_gripper
  - right_waist
  - right_shoulder
  - right_elbow
  - right_forearm_roll
  - right_wrist_angle
  - right_wrist_rotate
  - right_gripper
