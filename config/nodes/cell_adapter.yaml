# The real cell's adapter (svip_real_cell.adapter_node, node `cell_adapter`): the Interbotix arm
# drivers, the RealSense top camera and the segmentation model (config/real_cell.yaml) mapped onto
# the graph's interfaces, with the simulated cell's command limits.
/**:
  ros__parameters:
    config: real_cell.yaml      # the drivers' namespaces, joint names, gripper ends, camera topics
    rate_hz: 50.0               # commands sent to the drivers per second (config/cell.yaml's rate)
    on_limit: reject            # reject or clip commands beyond the joint and velocity limits
    # An arm is busy while its trajectory runs and then until its measured joints are within
    # settle_tolerance rad of the command, or settle_s after the trajectory's end: the executive
    # looks at the scene only then. Longer and looser than the bridge's (1 s, 0.005 rad): a real
    # arm lags its command and holds a small error under load.
    settle_s: 3.0
    settle_tolerance: 0.01
    # The camera's calibration: the pose in `world` (the cell's frame: the table top at z = 0,
    # metres) of the optical frame its images are in (the colour camera's, depth aligned to it).
    # These numbers are the simulated cell's top camera, 0.8 m above the table looking straight
    # down; on the real cell they are the extrinsics calibration's (README, "The real cell").
    camera_position: [0.0, 0.6, 0.8]
    camera_orientation: [1.0, 0.0, 0.0, 0.0]   # quaternion x, y, z, w
