# The cell's objects, each declared here once (svip.cell.objects.ObjectRegistry); setups
# (setups.yaml) say which of them a rollout places. Lengths in metres. Adding an object is data
# only: an entry here (its body, geoms and shape in the MJCF, or `added:` for one the scene
# builder makes), and the setups that place it.
#
#   label           the integer of the object in label images and clouds (>= 5: 0-4 are the
#                   cell parts background, table, robot, gripper_left, gripper_right). Recorded
#                   bags in data/demos store these numbers: do not renumber an object.
#   body            its MJCF body
#   joint           its free joint; absent for a fixed object (it stays where the MJCF has it)
#   geoms           its MJCF geoms (contacts, segmentation)
#   parts           optional: named subsets of the geoms (the insertion reward's socket walls
#                   and pin)
#   label_patterns  optional: fnmatch globs {geoms: [...], bodies: [...]} that give a geom the
#                   object's label; default: its geoms and its body by name
#   rest_z          the height of the body origin when it rests on the table (table top z = 0)
#   shape           half extents, for collision and perception: {box: [long, across, up]} or
#                   {cylinder: {radius: r, half_height: h}}; a box is also perception's model
#                   of a graspable object (svip.perception.models)
#   footprint_half  optional: half extents in the object's own x, y (default: the shape's)
#   graspable       true: perception measures it and skills may move it; false: fixed (a bin)
#   yaw_symmetry    optional: n, the object looks the same turned by 360/n degrees about its
#                   vertical axis, so its cloud tells its yaw only modulo that turn (a grasp
#                   learned from it is judged so, svip.learning.grasp_accuracy); 0: any turn.
#                   Default: a box 2 (its half turn), a cylinder 0; a square box says 4
#   copy_of         optional: the declared object this one is a copy of (the same shape); what
#                   was learned on that one (its grasp generators) serves this one too
#   added           optional: the scene builder (svip.cell.scene) adds the object, which the
#                   gym-aloha MJCF lacks, in the scene variants that ask for it: `position`
#                   [x, y] of its body, `rgba`; a free cylinder also `mass`, `com_z` (its
#                   centre of mass below the middle) and `friction`; an open box `wall`; a
#                   fixed box without `wall` is a solid block (its body at its middle,
#                   rest_z its half height), optionally turned by `yaw` and with `friction`
#
# docs/evaluation.md's z = 0.05 is ACT's drop height; the objects are placed at rest instead,
# so a setup's sampled (x, y, yaw) is exactly where they lie at t = 0.

peg:
  label: 5
  body: peg
  joint: red_peg_joint
  geoms: [red_peg]
  rest_z: 0.01
  shape: {box: [0.06, 0.01, 0.01]}
  graspable: true

socket:
  # Four plates span 0.12 x 0.044 x 0.044 around the pin.
  label: 6
  body: socket
  joint: blue_socket_joint
  geoms: [socket-1, socket-2, socket-3, socket-4, pin]
  parts:
    walls: [socket-1, socket-2, socket-3, socket-4]
    pin: [pin]
  label_patterns: {geoms: [pin, "socket-*"], bodies: [socket]}
  rest_z: 0.022
  shape: {box: [0.06, 0.022, 0.022]}
  graspable: true

pole:
  # The free, graspable pole of the `unsafe` setup, 0.3 m tall, standing on the table.
  label: 7
  body: pole
  joint: pole_joint
  geoms: [pole]
  rest_z: 0.15
  shape: {cylinder: {radius: 0.0175, half_height: 0.15}}
  graspable: true
  added:
    position: [0.0, 0.5]
    mass: 0.1
    com_z: -0.10         # a weighted foot, else it tips over
    friction: [1.0, 0.005, 0.0001]
    rgba: [0.9, 0.75, 0.1, 1.0]

bin:
  # An open box fixed on the table, for later goals (the cell's `bin` variant).
  label: 8
  body: bin
  geoms: [bin/floor, bin/wall-1, bin/wall-2, bin/wall-3, bin/wall-4]
  rest_z: 0.0
  shape: {box: [0.08, 0.06, 0.03]}   # 0.06 m high
  graspable: false
  added:
    position: [0.0, 0.85]
    wall: 0.004
    rgba: [0.45, 0.3, 0.2, 1.0]

cube:
  # The handoff's (ACT's Transfer Cube) red cube, in bimanual_viperx_transfer_cube.xml.
  label: 9
  body: box
  joint: red_box_joint
  geoms: [red_box]
  rest_z: 0.02
  shape: {box: [0.02, 0.02, 0.02]}
  yaw_symmetry: 4      # a cube: its quarter turns look the same
  # In another task's scene (the combined task's insertion MJCF) the scene builder adds it as
  # the Transfer Cube MJCF has it: 50 g, its inertia, friction and contact softness.
  added: &cube_body
    position: [0.2, 0.5]
    mass: 0.05
    inertia: [0.002, 0.002, 0.002]
    friction: [1.0, 0.005, 0.0001]
    solref: [0.01, 1.0]
    solimp: [2.0, 1.0, 0.01]
    rgba: [1.0, 0.0, 0.0, 1.0]
  graspable: true

# Table-to-Bin Clearance's other cubes (tasks.yaml `clearance`): the handoff's cube again, in
# other colours, each its own object and label (the scene builder adds those a placement places).

cube_2:
  label: 10
  body: box_2
  joint: box_2_joint
  geoms: [box_2]
  rest_z: 0.02
  shape: {box: [0.02, 0.02, 0.02]}
  yaw_symmetry: 4
  copy_of: cube
  added: {<<: *cube_body, rgba: [0.0, 0.6, 0.2, 1.0]}
  graspable: true

cube_3:
  label: 11
  body: box_3
  joint: box_3_joint
  geoms: [box_3]
  rest_z: 0.02
  shape: {box: [0.02, 0.02, 0.02]}
  yaw_symmetry: 4
  copy_of: cube
  added: {<<: *cube_body, rgba: [0.1, 0.3, 0.9, 1.0]}
  graspable: true

cube_4:
  label: 12
  body: box_4
  joint: box_4_joint
  geoms: [box_4]
  rest_z: 0.02
  shape: {box: [0.02, 0.02, 0.02]}
  yaw_symmetry: 4
  copy_of: cube
  added: {<<: *cube_body, rgba: [0.9, 0.5, 0.0, 1.0]}
  graspable: true

cube_5:
  label: 13
  body: box_5
  joint: box_5_joint
  geoms: [box_5]
  rest_z: 0.02
  shape: {box: [0.02, 0.02, 0.02]}
  yaw_symmetry: 4
  copy_of: cube
  added: {<<: *cube_body, rgba: [0.6, 0.1, 0.7, 1.0]}
  graspable: true

cube_6:
  label: 14
  body: box_6
  joint: box_6_joint
  geoms: [box_6]
  rest_z: 0.02
  shape: {box: [0.02, 0.02, 0.02]}
  yaw_symmetry: 4
  copy_of: cube
  added: {<<: *cube_body, rgba: [0.0, 0.7, 0.7, 1.0]}
  graspable: true

cube_7:
  label: 15
  body: box_7
  joint: box_7_joint
  geoms: [box_7]
  rest_z: 0.02
  shape: {box: [0.02, 0.02, 0.02]}
  yaw_symmetry: 4
  copy_of: cube
  added: {<<: *cube_body, rgba: [0.9, 0.2, 0.5, 1.0]}
  graspable: true

cube_8:
  label: 16
  body: box_8
  joint: box_8_joint
  geoms: [box_8]
  rest_z: 0.02
  shape: {box: [0.02, 0.02, 0.02]}
  yaw_symmetry: 4
  copy_of: cube
  added: {<<: *cube_body, rgba: [0.5, 0.5, 0.1, 1.0]}
  graspable: true

corner_bin:
  # Table-to-Bin Clearance's bin (the paper's: at the table's top-left corner), larger than
  # `bin` so that eight cubes lie in it side by side. Out of the right arm's reach (its inside
  # is 0.75 m or more from the right arm's base; grasps from above end near 0.71 m,
  # setups.yaml `unreachable`), so cubes only the right arm reaches go to the left arm first.
  label: 17
  body: corner_bin
  geoms: [corner_bin/floor, corner_bin/wall-1, corner_bin/wall-2, corner_bin/wall-3, corner_bin/wall-4]
  rest_z: 0.0
  shape: {box: [0.11, 0.08, 0.03]}   # 0.06 m high
  graspable: false
  added:
    position: [-0.34, 0.84]
    wall: 0.004
    rgba: [0.45, 0.3, 0.2, 1.0]

# The `tilted` setups' supports (setups_handoff.yaml, setups.yaml `tilted`): fixed solid bars
# on the table, long along world y, that a setup leans an object on (`lean:`), its bottom face
# on the bar's top edge. A bar's height fixes the tilts it can hold (svip.cell.setups
# _lean_pose: the edge must touch the face between the point below the object's centre of mass
# and its far edge, 10 % of the face to spare).

wedge:
  # The cube's (0.04 m faces): 8 mm high, so the cube leans at 15-40 deg (it touches 12-31 mm
  # along its face).
  label: 18
  body: wedge
  geoms: [wedge]
  rest_z: 0.004
  shape: {box: [0.10, 0.015, 0.004]}
  graspable: false
  added:
    position: [0.12, 0.5]
    yaw: 1.5707963267948966
    friction: [1.0, 0.005, 0.0001]
    rgba: [0.35, 0.35, 0.4, 1.0]

block:
  # The peg's (0.12 m long): 36.8 mm high, so the peg leans at 20-34 deg (it touches 66-107 mm
  # along its length). No single bar holds a peg from 15 to 40 deg: the touch, bar height over
  # the tilt's sine, would range over a factor of 2.5 (sin 40 / sin 15), and it may range from
  # 72 to 108 mm only (a factor of 1.5).
  label: 19
  body: block
  geoms: [block]
  rest_z: 0.0184
  shape: {box: [0.10, 0.015, 0.0184]}
  graspable: false
  added:
    position: [0.22, 0.5]
    yaw: 1.5707963267948966
    friction: [1.0, 0.005, 0.0001]
    rgba: [0.35, 0.35, 0.4, 1.0]
