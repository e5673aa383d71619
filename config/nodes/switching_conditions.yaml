# The switching-condition service (svip_policy.switching_condition_service, node
# `switching_conditions`): service get_switching_condition (svip_msgs/srv/GetSwitchingCondition).
# Checkpoints are those `svip train` writes; a relative file name is looked up in models_dir
# (relative to config/ unless absolute). A missing checkpoint stops the node with an error
# naming the file.
/**:
  ros__parameters:
    models_dir: skills/insertion/models
    skill: insertion                 # the skill whose generators this node serves
    skill_aliases: [insert]          # other names accepted in requests (the PDDL action)
    q_generator: q_generator.pt      # P(q), q = <q_pre, q_eff> (24 numbers)
    objects: [peg, socket]           # objects with a trajectory generator P(tau_o | C_o)
    grippers: [right, left]          # the gripper that holds each object (as demonstrated)
    tau_generators: [tau_peg.pt, tau_socket.pt]   # one per object (svip train: tau_<object>.pt)
    joint_sampling: true             # all variables in one DDPM chain (combined score, Eq. 2)
    max_samples: 64                  # num_samples above this is a bad request
    threads: 1                       # torch threads (as learning.yaml: two collapse under shared cores)
