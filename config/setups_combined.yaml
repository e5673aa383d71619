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
