# The switching-condition service (svip_policy.switching_condition_service, node
# `switching_conditions`): service get_switching_condition (svip_msgs/srv/GetSwitchingCondition).
# Checkpoints are those `svip train` writes; a relative file name is looked up in models_dir
# (relative to config/ unless absolute). A missing checkpoint stops the node with an error
# naming the file. Empty parameters ("", [""]) are the skill folder's (config/skills/<skill>/:
# skill.yaml, models/).
/**:
  ros__parameters:
    skill: insert                    # the skill (config/skills/<skill>/, its PDDL action) whose generators this node serves
    models_dir: ""                   # "": the skill folder's models/
    q_generator: q_generator.pt      # P(q), q = <q_pre, q_eff> (24 numbers)
    objects: [""]                    # objects with a trajectory generator P(tau_o | C_o) ([""]: skill.yaml's tau_objects)
    grippers: [""]                   # the gripper that holds each object ([""]: skill.yaml's holders)
    tau_generators: [""]             # one per object ([""]: svip train's tau_<object>.pt)
    joint_sampling: true             # all variables in one DDPM chain (combined score, Eq. 2)
    max_samples: 64                  # num_samples above this is a bad request
    threads: 1                       # torch threads (as learning.yaml: two collapse under shared cores)
