# The learned services of svip_policy that config/graphs/cell.yaml does not run (the planner
# node loads the same models in process): switching conditions (get_switching_condition) and
# the feasibility validator (check_feasibility), each on the shipped checkpoints of its skill.
# Run beside the cell graph on the same ROS domain, or alone (the services need no other node).
graph:
  name: learned_services
  on_node_exit: shutdown
  shutdown_timeout_s: 10.0
nodes:
  - name: switching_conditions
    module: svip_policy.switching_condition_service
    params: nodes/switching_conditions.yaml
  - name: feasibility
    module: svip_policy.feasibility_service
    params: nodes/feasibility.yaml
