# The learned services of svip_policy alone, as config/graphs/cell.yaml runs them: switching
# conditions (get_switching_condition) and the feasibility validator (check_feasibility), each
# on the shipped checkpoints of its skill. To run them apart from the cell: alone (they need no
# other node) or beside a graph without them (not beside cell.yaml on its ROS domain: each
# service would have two servers).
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
