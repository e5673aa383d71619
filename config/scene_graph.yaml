# Scene graphs Gr(s_t) from perception output, event-driven sequences G(D) and their segmentation
# into operations (svip.scene_graph). Lengths in metres, times in seconds, gripper opening
# normalized 0 (closed) .. 1 (open). World = table frame, table top at z = 0.

# The two arms in order; Observation.joint_positions holds, per arm in this order, the arm's
# joints then its gripper (6 + 1 each, 14 in all).
arms: [left, right]
arm_joints: 6

# The support region every scene has (the paper's rho_0). Its frame is the world frame.
table:
  name: table
  height: 0.0

# Named regions other than the table (pads, a bin). Each: {name, x, y, z, half_x, half_y,
# container}; z is the height of the surface an object rests on, container true for a bin
# (an object resting in it is In(bin, o)). svip.scene_graph.regions_from_cell adds the cell's
# pads and bin from cell.yaml instead.
regions: []

# Every edge change (on -> off or off -> on) must be read on this many consecutive observations
# that see the things involved before it is accepted (dwell), on top of the separate on / off
# thresholds below (hysteresis). Steps where an object is not seen neither count nor reset.
dwell_frames: 3

grasp:
  # AtGrasp(h, o, g) turns on when the gripper is closing (opening below close_on) AND the object
  # (nearest cloud point, its fitted box, or its centre) lies within distance_on of p_H; it turns
  # off when the opening rises above open_off OR the distance exceeds distance_off. The fingers
  # stop on the object: at 0.32 on the peg and at 0.65 on the (wider) socket in the recorded
  # demonstrations, from about 1.0 open, so close_on sits just below open.
  close_on: 0.85
  open_off: 0.93
  # Below this opening the fingers have closed past every object's width (they stop at 0.32 on
  # the peg, 0.53-0.59 on the cube, 0.65 on the socket) and hold nothing: no AtGrasp, and the
  # held account ends. A taker that closed on no cube (at 0.18) was taken to hold it.
  empty_below: 0.2
  distance_on_m: 0.03
  distance_off_m: 0.05

rest:
  # AtPose / AtRelativePose: the object's lowest point (cloud minimum z, or centre z minus its
  # half height) is within height_on of the supporting surface, and the object is not grasped.
  # Off above height_off.
  height_on_m: 0.012
  height_off_m: 0.025
  # The object's centre must lie inside a region's rectangle grown by this margin to rest on it.
  region_margin_m: 0.0

contact:
  # Contact(o1, o2): the two objects' clouds (or box surfaces when no cloud) come within
  # distance_on; off beyond distance_off. A top camera sees mostly the upward faces, so two
  # touching objects' visible points stay apart: in the recorded insertions the peg's and the
  # socket's visible points come to 1.7 cm when the peg is in the socket (3 cm or more before).
  distance_on_m: 0.02
  distance_off_m: 0.03
  # Points sampled per square metre of box surface when an object has a box but no cloud.
  box_points_per_m2: 40000

segmentation:
  # A pick starts when the gripper centre comes within this distance of the object (and stays
  # within it until the grasp); a place starts when the held object comes within this distance
  # of where it is released. Before it, the arm is in transit / transfer.
  approach_radius_m: 0.10
  # Bimanual coordination (the start of a contact-rich segment before any contact): both grippers
  # hold an object, the distance between them shrinks at least min_closing_speed, and every
  # gripper that moves faster than min_speed moves towards the other one (cosine >= min_cosine).
  # The transfer to the meeting point also heads roughly towards the other gripper (cosine up
  # to about 0.85 in the recorded demonstrations); the insertion moves straight at it (~1).
  coordination:
    velocity_window_frames: 15
    min_closing_speed_mps: 0.015
    min_speed_mps: 0.01
    min_cosine: 0.95
    # Runs separated by at most this many frames are one run (noise tolerance).
    max_gap_frames: 8
    # A coordination run without any contact counts as a bimanual operation only when it lasts
    # at least this many frames and ends before the demonstration does.
    min_frames: 15
  # Names of the bimanual skills in the order they occur in a demonstration; further ones are
  # biop<i>.
  bimanual_names: [insert]

decision_variables:
  # tau_o is resampled to this many poses (uniform in time) from the start of the pick's approach
  # through the grasp.
  trajectory_length: 32
  # Frames after the grasp onset included in tau_o (the closing of the fingers).
  frames_after_grasp: 0
  # C_o is subsampled (or repeated) to this many points, with this seed.
  cloud_points: 512
  seed: 0
  # The grasps a skill ends with (the handoff's taker) are measured over the last this many
  # frames of T_eff, where the taker alone holds the object.
  end_grasp_frames: 10

operators:
  # An edge that is in both G_pre and G_eff keeps its symbol in EffGeom when its value moved less
  # than this; otherwise the effect has a new (primed) symbol.
  same_position_m: 0.01
  same_configuration_rad: 0.05
