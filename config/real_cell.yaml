# The real ALOHA cell's drivers, as the cell adapter (svip_real_cell.adapter_node) maps them onto
# the graph's own interfaces (docs/interfaces.md, "The real cell's adapter"). Read by
# svip.real_cell.settings; the stand-in driver of the tests (svip_standin.aloha_driver) speaks
# the same.

# The Interbotix X-Series driver (interbotix_xs_sdk), one per puppet arm, in its namespace:
# <namespace>/joint_states (sensor_msgs/JointState), <namespace>/commands/joint_group
# (interbotix_xs_msgs/JointGroupCommand) and <namespace>/commands/joint_single
# (interbotix_xs_msgs/JointSingleCommand).
arms:
  left: puppet_left
  right: puppet_right
driver:
  arm_group: arm                 # the joint group of the six arm joints (position mode, rad)
  gripper_joint: gripper         # the gripper motor's joint (single command, position mode, rad)
  # the driver's names of the arm's six joints, in the cell's order (svip.action_layout)
  joints: [waist, shoulder, elbow, forearm_roll, wrist_angle, wrist_rotate]
  finger_joint: left_finger      # its position (m) in joint_states tells the gripper's opening
# The puppet gripper's two ends, as the ALOHA cell calibrates them: the finger's position (m) in
# joint_states and the gripper motor's command (rad), closed and open. The graph's gripper value
# is 0 (closed) to 1 (open), linear between them.
gripper:
  finger_closed: 0.01844
  finger_open: 0.05800
  motor_closed: -0.6213
  motor_open: 1.4910
# The top camera: a RealSense (realsense2_camera) named cam_high, depth aligned to colour.
camera:
  depth: /cam_high/camera/aligned_depth_to_color/image_raw        # 16UC1, depth_scale m per unit
  depth_info: /cam_high/camera/aligned_depth_to_color/camera_info
  color: /cam_high/camera/color/image_raw                       # rgb8: what the segmentation model reads
  color_info: /cam_high/camera/color/camera_info
  depth_scale: 0.001             # metres per depth unit (the D4xx default: millimetres)
  frame_rate_hz: 10.0            # frames forwarded to the graph at most this often (0: every one)
# The segmentation model the operator adds (not part of either driver): mono8 labels of the
# colour image (docs/interfaces.md, "Labels"), the colour frame's size, frame and stamp.
segmentation:
  labels: /cam_high/segmentation/image_raw
  pair_tolerance_s: 0.02         # labels pair with the depth frame stamped this close to theirs
