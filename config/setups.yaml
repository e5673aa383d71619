# The insertion task's setups (tasks.yaml `insertion`): initial object placement per setup
# (docs/evaluation.md "Setups"). World = table frame, metres,
# radians. Ranges are [low, high] of uniform distributions; a rollout is (setup, seed).
# Each setup lists the objects it places (declared in objects.yaml), in the order they are
# drawn: each object's x, then y, then yaw (from the setup's `yaw` unless the object has its
# own; a fixed range [a, a] draws nothing). An object with `clear_of` (an upright cylinder) is
# drawn again, up to max_tries times, until it keeps its distances to those objects.
# `sampler:` picks how (svip.cell.setups SAMPLERS): `boxed` (default) as above, `unreachable`.
# `fixtures:` fixed objects (objects.yaml: no joint, `added:`) the setup puts in the scene where
# the cell's layout has them. An object with `lean: {support, side, tilt, along}` leans on one
# of them (a solid bar) instead of lying flat: one bottom edge on the table, its bottom face on
# the bar's top edge on the bar's own `side` (-1: -y, 1: +y), tilted up by `tilt` (drawn)
# about the bar's long axis, its centre `along` (drawn) from the bar's middle; a tilt the bar's
# height cannot hold is refused. `settle_s:` simulated seconds the cell lets the objects settle
# after placing them (the arms holding the start pose; the episode then starts at time 0).

setups:
  id:
    objects:
      peg: {x: [0.10, 0.20], y: [0.40, 0.60]}
      socket: {x: [-0.20, -0.10], y: [0.40, 0.60]}
    yaw: [0.0, 0.0]
  xy-ood:
    objects:
      peg: {x: [0.05, 0.30], y: [0.375, 0.625]}
      socket: {x: [-0.30, -0.05], y: [0.375, 0.625]}
    yaw: [0.0, 0.0]
  xyh-ood:
    objects:
      peg: {x: [0.05, 0.30], y: [0.375, 0.625]}
      socket: {x: [-0.30, -0.05], y: [0.375, 0.625]}
    yaw: [-1.5707963267948966, 1.5707963267948966]
  unreachable:
    # Both objects on one half, chosen at random; each object's yaw U(-pi, pi).
    sampler: unreachable
    objects: [peg, socket]
    halves:
      right: {x: [0.05, 0.30], y: [0.375, 0.625]}
      left: {x: [-0.30, -0.05], y: [0.375, 0.625]}
    yaw: [-3.141592653589793, 3.141592653589793]
    # The arm that must hold each object in the insertion (docs/evaluation.md).
    holders: {peg: right, socket: left}
    # Non-overlapping: the objects' bounding circles (peg 0.061, socket 0.064) do not touch.
    min_separation: 0.13
    # The object on the far half (the socket on the right half, the peg on the left half) must be
    # out of reach of the arm that must hold it: its xy distance from that arm's base is at
    # least this. Beyond it no grasp from above (gripper within 30 deg of straight down, as
    # ACT's scripted grasps) is kinematically feasible (checked in
    # test/test_cell_setups.py with svip.cell.kinematics).
    min_distance_from_holder: 0.71
    max_tries: 1000
  unsafe:
    objects:
      peg: {x: [0.10, 0.20], y: [0.40, 0.60]}
      socket: {x: [-0.20, -0.10], y: [0.40, 0.60]}
      pole:
        x: [-0.05, 0.05]
        y: [0.40, 0.60]
        yaw: [0.0, 0.0]
        clear_of: [peg, socket]
        # docs/evaluation.md: more than 0.05 m in xy from peg and socket (centre to centre) ...
        min_centre_distance: 0.05
        # ... and never touching them: pole surface to each object's footprint, in xy.
        min_surface_gap: 0.01
        max_tries: 1000
    yaw: [0.0, 0.0]
  tilted:
    # The peg leaning on the fixed bar `block` (objects.yaml) at 20-34 deg, its end toward the
    # right arm raised (yaw 0, as in `id`); the socket as in `id`. Drawn: the peg's tilt, where
    # along the bar, then the socket's x, y.
    fixtures: [block]
    objects:
      peg:
        lean:
          support: block
          side: 1         # the bar's own +y side (turned by 90 deg: world -x)
          tilt: [0.35, 0.59]                          # 20.1-33.8 deg
          along: [-0.08, 0.08]                        # y 0.42-0.58
      socket: {x: [-0.20, -0.10], y: [0.40, 0.60]}
    yaw: [0.0, 0.0]
    settle_s: 2.0

