# Perception as the real cell would have it: one top depth camera (the paper's single RealSense)
# whose depth and segmentation renders become world-frame point clouds. Nothing here reads object
# poses from the simulator: the segmentation render stands in for the video segmentation tool.

# The camera the learners and planners perceive through, at the learning resolution.
camera:
  name: top
  width: 320
  height: 240
  # A RealSense D435 reads reliably to about 3 m; farther pixels (and the sky) are missing (0).
  max_range_m: 3.0

# All cameras a recorder or the bridge may publish (names in the MJCF).
cameras: [top]

# Pictures for people (`svip render`).
picture:
  camera: top
  width: 640
  height: 480

# Semantic labels from segmentation ids. For each geom, the first label with a geom-name or
# body-name pattern (fnmatch globs) that matches wins; no match is `background`. The objects
# come first, in the order of objects.yaml, which declares their labels and patterns; then the
# cell parts, in this order: gripper_left, gripper_right, table, robot (background is
# implicit). The cell's flat pads ("pad/<name>") count as table.
labels:
  gripper_left:
    geoms: ["vx300s_left/10_*_gripper_finger"]
    bodies: ["vx300s_left/*_finger_link"]
  gripper_right:
    geoms: ["vx300s_right/10_*_gripper_finger"]
    bodies: ["vx300s_right/*_finger_link"]
  table:
    geoms: [table, "pad/*"]
    bodies: [table]
  robot:
    geoms: ["vx300s_left/*", "vx300s_right/*"]
    bodies: ["vx300s_left*", "vx300s_right*"]

clouds:
  # Voxel grid for every per-label cloud (a 240x320 top-camera pixel covers about 5 mm of table).
  voxel_size_m: 0.003
  # Coarser grids for the big plain surfaces keep filtering fast (110k table points at 480x640).
  voxel_size_by_label:
    table: 0.01
    robot: 0.006
  # open3d statistical outlier removal (skipped on clouds with fewer points than nb_neighbors).
  statistical_outliers:
    nb_neighbors: 12
    std_ratio: 2.5
  # open3d radius outlier removal: drop points with fewer than nb_points within radius_m.
  radius_outliers:
    nb_points: 3
    radius_m: 0.015
  # The clouds of these labels are voxel-downsampled only, not outlier-filtered: nothing reads
  # their points but a view of the scene cloud (the table's height is the median of its
  # pixels' points; the planner's table and arms are the model's). The filters kept 97-99 % of
  # their voxels (what they drop is the table's rim and sparse bits of the arms) and took half
  # of perceive's CPU time at 640x480. Objects and grippers are always filtered.
  unfiltered_labels: [table, robot]
  # An object or gripper seen with fewer points has no centre (None).
  min_points: 8
  # The objects whose clouds get a centre, half-extents and yaw are the graspable ones of
  # objects.yaml (an `objects: [names]` list here would override); the gripper label of each arm:
  grippers:
    left: gripper_left
    right: gripper_right
  # A pixel next to an object that is nearer than the object by this much hides part of it
  # (Perception.object_occlusion is the fraction of the object's outline so hidden).
  occlusion_margin_m: 0.005
  # Object masks are made consistent with the depth (a segmenter's masks err by a few pixels
  # at their borders): object pixels within table_clearance_m of the table plane are table
  # (a mask that bled onto the table), and table or background pixels next to a mask standing
  # higher than that are the object's, up to mask_growth_px pixels out (a mask that fell
  # short; realistic masks err by up to 3). The clearance is above the depth noise at the
  # table (sigma 2.3 mm at the top camera's 0.8 m; a 0.3 deg calibration tilt lifts the far
  # edge of the plane by 1.6 mm) and below the peg's 20 mm top.
  table_clearance_m: 0.008
  mask_growth_px: 4
  # A resting object's mask pixels higher than its model are an arm or gripper above it and
  # cut, except where they rise from its own pixels by at most ramp_step_m from one pixel to
  # the next, away from the arms and below the model's diagonal: the raised end of an object
  # leaning on something (the tilted setups; cut, the tilted peg's cloud kept its lowest 2 cm
  # and its box centre lay 18-48 mm off). 0: cut them all. Above a 45 deg ramp's rise over a
  # pixel (about 1.5 mm) and 1.5 sigma of realistic depth noise between two pixels (3.3 mm):
  # under that noise part of a raised end may stay cut.
  # Off (0) by default: at 0.005 a flat scene's peg, moved after planning, was perceived 14 cm
  # low and the replanned insertion failed (test_world_faults[moved_after_planning]); the
  # tilted setups' figures in the README were measured at 0.005.
  ramp_step_m: 0.0
  # A lifted object of known model (a box-shaped object of objects.yaml: its shape) keeps only the points within its model's half-extents plus
  # held_trim_m of their median (along, across) and its height above it: a mask bled onto the
  # fingers that hold it takes finger points beside and above it. Relative to the object's own
  # points, so the calibration error cancels; above the depth noise (2 mm).
  held_trim_m: 0.004
  # An object resting on the table whose points spread past its declared footprint (its
  # shape in objects.yaml, box or cylinder) by more than overflow_m loses the points beyond
  # the footprint (plus held_trim_m, from their median) that lie overflow_m or more below
  # the median height of those within it: its mask bled onto a lower neighbour (the unsafe
  # pole's onto the socket's top beside it stood a 9 cm wide pole box over the socket, and no
  # grasp of the socket was free of it). Above the depth noise and the side faces' few
  # millimetres; 0: off.
  overflow_m: 0.01
  # An object resting on the table, partly hidden by something nearer (an arm over one end),
  # whose visible box is shorter or narrower than its model by min_shortfall_m, gets the
  # model's footprint placed where it agrees with the frame: its visible points inside (within
  # inside_tolerance_m), and no surface lower than its top by free_margin_m seen through it
  # (deeper than free_tolerance_m). The placement is searched on a search_step_m grid, at
  # every yaw in coarse_yaw_step_rad steps (the visible part's own axis may be far off), then
  # around the best ones in yaw_step_rad steps, and kept when at most max_disagreement of that
  # evidence contradicts it; the object's cloud then gets points on the hidden part of its top
  # face.
  completion:
    enabled: true
    min_shortfall_m: 0.0
    inside_tolerance_m: 0.002
    free_tolerance_m: 0.001
    free_margin_m: 0.005
    search_step_m: 0.001
    coarse_yaw_step_rad: 0.02
    yaw_step_rad: 0.005
    max_disagreement: 0.03
    # visible points topped lower than the model's top by more than this are no top face of
    # it: not completed (a lifted object's mask bled onto the table behind it, topped 2.8 cm
    # below; a socket the fingers hold just off the table shows points 1.5 cm below its top,
    # and is completed)
    max_top_drop_m: 0.02
  # A resting elongated object's lean (svip.perception.clouds.lean_angle): the rise of its top
  # face along its axis, read when its long half extent is min_elongation times the next or
  # more (the peg, the socket; not the cube). A rise under min_deg is lying flat (a flat peg
  # reads within 1 deg; the tilted setup's peg leans 20-34 deg). A leaning object is not
  # completed flat, and the planner takes its frame tilted (planning.scene PerceivedObject.pitch).
  tilt:
    min_deg: 8.0
    bin_m: 0.01
    top_percentile: 90.0
    inlier_m: 0.004
    min_bins: 4
    min_elongation: 2.0
  # The scene cloud takes the cell parts (table, robot, gripper_left, gripper_right) and then
  # every object of objects.yaml, in that order (background never; a `scene_labels:` list here
  # would override).
  centre:
    # The object box spans these percentiles of its points on each axis (robust to stray points).
    box_percentile: 2.0
    # Seen from above, the bottom of an object is hidden. An object rests on the table (the
    # median height of the table cloud) when its lowest visible point is within support_snap_m
    # of that plane, or when no gripper point is within held_distance_m of it (nothing holds
    # it, so it stands on a support); its box then extends down to the table plane. The
    # socket's sides are barely seen and its top is 4.4 cm high, so support_snap_m must exceed
    # that; held objects lifted higher keep the box of their visible points.
    snap_bottom_to_table: true
    support_snap_m: 0.06
    held_distance_m: 0.02

# Optional depth-noise model of a single RealSense D4xx (off unless enabled or asked for).
noise:
  enabled: false
  seed: 0
  # Gaussian depth noise with sigma = sigma_base_m + sigma_quadratic_per_m * z^2 (z in m).
  sigma_base_m: 0.001
  sigma_quadratic_per_m: 0.002
  # Fraction of pixels that go missing at random.
  dropout_prob: 0.01
  # Pixels next to a depth step larger than edge_threshold_m go missing with edge_drop_prob,
  # within edge_width_px of the step (the stereo shadow at object borders).
  edge_threshold_m: 0.01
  edge_drop_prob: 0.6
  edge_width_px: 1
  # Depth quantization step (the D4xx depth unit); 0 turns it off.
  depth_unit_m: 0.001

# What perception gets (svip.perception.profiles; `svip eval --perception NAME`, the bridge
# node's `perception_profile`). `ideal`: the renders as they are. `realistic`: the real cell
# (PROTOCOL.md): the depth-noise model above on; segmentation errors as a video segmenter makes
# them, drawn per frame and object (the mask eroded or dilated by ring_px pixels, so its label
# bleeds onto the gripper, table or arm at its border or theirs onto it; the object missed in a
# whole frame with miss_prob); the calibrated camera pose off the true one by up to
# max_translation_m and max_rotation_deg, drawn once per trial; frames latency_s old.
profiles:
  ideal:
    depth_noise: false
  realistic:
    depth_noise: true
    segmentation:
      ring_px: [1, 3]
      miss_prob: 0.03
    extrinsics:
      max_translation_m: 0.003
      max_rotation_deg: 0.3
    latency_s: 0.06

# Evidence kept across one trial's frames (svip.perception.evidence): an object missed in a
# frame keeps its last measurement for max_age_s; an object resting still (within still_m)
# is measured by the median of its last `frames` measurements. An observation of the still
# cell takes first_frames frames at a trial's start (the peg, 4 px wide, is gone from about a
# third of realistic frames: its mask eroded by 2-3 px or missed), and up to extra_frames
# more while an object seen before is missed (in-process cells: svip.execution.cell).
# A measurement that cannot be of the object, its box footprint off its model's by more than
# footprint_tolerance of each half-extent (footprint_floor_m at least), is replaced by the
# object's last good one, moved with the gripper that carries it by forward kinematics
# (realistic frames: a 3 px erosion leaves 8-60 points of the held peg, a box 0.8-3.4 cm long).
# An object off the table is carried when its centre is within carry_distance_m of a gripper's
# centre frame (the peg and socket are held 6-9 cm from their centres; one resting on the table
# is carried by nothing, whatever hovers over it); a carried stand-in serves for
# carry_max_age_s, a still one for max_age_s. (A check of a carried object's top against its
# carried stand-in was tried and dropped: one tall box taken as good made every good frame
# after it look wrong.)
evidence:
  frames: 5
  still_m: 0.01
  max_age_s: 0.5
  first_frames: 5
  extra_frames: 3
  # ... and up to first_extra_frames more while an object its setup places (setups.yaml's
  # list: what is on the table, not where) is not seen yet: the peg, far from the image's
  # centre, was gone from the first 6 of 7 frames of two unsafe trials (seeds 620002 and
  # 630002), which then planned without it
  first_extra_frames: 10
  footprint_tolerance: 0.25
  footprint_floor_m: 0.004
  carry_distance_m: 0.1
  carry_max_age_s: 2.0
