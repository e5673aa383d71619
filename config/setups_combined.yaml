# The combined task's setups (tasks.yaml `combined`; docs/evaluation.md "One cell, several
# skills"). Keys as in setups.yaml: world = table frame, metres, radians, uniform [low, high]
# ranges, a rollout is (setup, seed). Each setup brings its goal (`goal:`, a PDDL formula that
# `svip eval --goal` overrides). The bin stands where objects.yaml puts it (0, 0.85).

setups:
  multiple-instructions:
    # The paper's Multiple Instructions: hand the cube over, drop it in the bin, insert. The
    # peg and socket lie as in the insertion's `id`; the cube lies in front of the peg, on the
    # right arm's side (5 cm or more from the peg's footprint), where its grasps are the
    # handoff's demonstrated ones (any yaw is `ood`'s).
    goal: (and (DoneBiOp handoff) (DoneBiOp insert) (In bin cube))
    objects:
      peg: {x: [0.10, 0.20], y: [0.40, 0.60]}
      socket: {x: [-0.20, -0.10], y: [0.40, 0.60]}
      cube: {x: [0.05, 0.20], y: [0.25, 0.32]}
    yaw: [0.0, 0.0]
  reconfiguration:
    # Insertion and Reconfiguration: insert, then put the joined pair on a pad. The peg and
    # socket lie as in the insertion's `id`, behind the pad (none of them starts on it); the
    # pad is a named region on the table in front of where the insertion's demonstrations
    # meet (0, 0.5, 0.15), long enough for the pair (socket and peg centres 0.10 m apart
    # along their axis, 0.22 m end to end). The goal asks what the robot's scene graph can
    # see and the referee judges on true poses: the socket resting on the pad, the peg over it
    # (its far end on the pad; the socket holds it up by 1-2 mm), the peg touching the
    # socket (still in it: one fallen out touches nothing of it), and the insertion done.
    goal: (and (DoneBiOp insert) (On socket pad) (On peg pad) (Contact peg socket))
    regions: ["pad:0.0,0.34,0.16,0.05"]
    objects:
      peg: {x: [0.10, 0.20], y: [0.45, 0.60]}
      socket: {x: [-0.20, -0.10], y: [0.45, 0.60]}
    yaw: [0.0, 0.0]
