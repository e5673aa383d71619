# The simulated ALOHA cell (see docs/evaluation.md "The cell").
# Read by svip.cell.scene and svip.cell.env. Lengths in metres, angles in radians.

# The gym-aloha MJCF, found inside the installed gym_aloha package's assets folder.
mjcf: bimanual_viperx_insertion.xml

control:
  rate_hz: 50            # one InsertionCell.step per 0.02 s
  physics_substeps: 10   # 10 MuJoCo steps of the model's 0.002 s per control step
  timestep: 0.002        # checked against the model; a mismatch is an error

arms:
  # Arm name -> MJCF prefix of its bodies, joints and actuators.
  left: vx300s_left
  right: vx300s_right

# The six arm joints, in action order (the MJCF names are "<prefix>/<joint>").
arm_joints: [waist, shoulder, elbow, forearm_roll, wrist_angle, wrist_rotate]
finger_joints: [left_finger, right_finger]

# Start pose per arm (docs/evaluation.md): six joints, then the two finger joints.
start_pose:
  arm: [0.0, -0.96, 1.16, 0.0, -0.3, 0.0]
  fingers: [0.02239, -0.02239]

limits:
  # Joint position limits come from the MJCF joint ranges.
  # Velocity limits are not in the MJCF: the Interbotix vx300s URDF gives pi rad/s per joint.
  # A command may move each arm joint target by at most velocity * (1 / rate_hz) from the
  # previous target.
  velocity: [3.14159, 3.14159, 3.14159, 3.14159, 3.14159, 3.14159]
  tolerance: 1.0e-6      # slack on both checks for floating-point round-off

gripper:
  # Normalized gripper command g in [0, 1] -> left finger joint target
  # closed + g * (open - closed); the right finger gets the negative. These are the finger
  # actuators' ctrlrange ends in the MJCF (0.021 .. 0.057).
  closed: 0.021
  open: 0.057
  # The gripper-centre site, added to each "<prefix>/gripper_link" body: between the two
  # fingers, 1.4 cm behind the fingertips (which end at x = 0.154 in that frame). Its frame is
  # the gripper_link frame: x points out of the gripper, y is the fingers' closing axis.
  centre_site: gripper_centre
  centre_offset: [0.14, 0.0, 0.0]

objects:
  # Object name -> MJCF body, free joint, geoms (for contacts and segmentation) and the height
  # of the body origin when the object rests flat on the table (table top at z = 0).
  # docs/evaluation.md's z = 0.05 is ACT's drop height; the objects are placed at rest instead, so
  # the sampled (x, y, yaw) is exactly where they lie at t = 0.
  peg:
    body: peg
    joint: red_peg_joint
    geoms: [red_peg]
    rest_z: 0.01
    footprint_half: [0.06, 0.01]     # half extents in the object's own x, y
  socket:
    body: socket
    joint: blue_socket_joint
    geoms: [socket-1, socket-2, socket-3, socket-4, pin]
    rest_z: 0.022
    footprint_half: [0.06, 0.022]

contacts:
  # Geom names for the reward (ACT's InsertionTask contact pairs).
  table: table
  peg: red_peg
  pin: pin
  socket: [socket-1, socket-2, socket-3, socket-4]
  left_finger: vx300s_left/10_left_gripper_finger
  right_finger: vx300s_right/10_right_gripper_finger

pole:
  # The free, graspable pole of the `unsafe` setup (only in the scene variant that has it).
  body: pole
  joint: pole_joint
  geom: pole
  radius: 0.0175
  half_height: 0.15      # 0.3 m tall, standing on the table
  mass: 0.1
  com_z: -0.10           # centre of mass below the middle (a weighted foot), else it tips over
  friction: [1.0, 0.005, 0.0001]
  rgba: [0.9, 0.75, 0.1, 1.0]

pads:
  # Flat named regions on the table, visual only (no collision), for later goals.
  # Each: {name, x, y, half_x, half_y, rgba}. Geom name: "pad/<name>". None by default.
  thickness: 0.0005
  regions: []

bin:
  # An open box fixed on the table, for later goals. Geom names "bin/floor", "bin/wall-1..4".
  x: 0.0
  y: 0.85
  half_x: 0.08
  half_y: 0.06
  height: 0.06
  wall: 0.004
  rgba: [0.45, 0.3, 0.2, 1.0]

kinematics:
  # IK of the gripper-centre site's 6-D pose (svip.cell.kinematics): damped least squares on
  # MuJoCo Jacobians, joints clamped to their ranges, random restarts.
  position_tolerance: 1.0e-3     # success: within 1 mm ...
  rotation_tolerance_deg: 0.5    # ... and 0.5 degrees of the target
  converge_position: 1.0e-5      # iterate until this close (well inside the tolerance)
  converge_rotation: 1.0e-4      # rad
  damping: 1.0e-2                # DLS damping lambda
  max_step: 0.4                  # rad per iteration, per joint
  max_iterations: 60
  restarts: 12                   # random joint configurations tried after the initial guess
  reachable_restarts: 4          # fewer for the cheap is_reachable check
  seed: 0                        # restarts are drawn from a generator with this seed
