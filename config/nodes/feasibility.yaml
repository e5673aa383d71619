# The feasibility service (svip_policy.feasibility_service, node `feasibility`): service
# check_feasibility (svip_msgs/srv/CheckFeasibility), the validator xi and SafeBiOp.
# The checkpoint is the one `svip train` writes; a relative file name is looked up in
# models_dir (relative to config/ unless absolute; "": the skill folder's models/). A missing checkpoint stops the node with an
# error naming the file.
/**:
  ros__parameters:
    skill: insert                    # the skill (config/skills/<skill>/, its PDDL action) whose validator this node serves
    models_dir: ""                   # "": the skill folder's models/
    validator: validator.pt          # FeasibilityValidator (q_dim 12; a q_dim 14 one gets the grippers' training mean)
    margin: 0.03                     # metres; used when a request's margin is 0 (planner.yaml's safety_margin_m)
    max_queries: 100000              # configurations x obstacles above this is a bad request
    threads: 1                       # torch threads (as learning.yaml: two collapse under shared cores)
