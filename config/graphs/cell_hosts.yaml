# The graph of config/graphs/cell.yaml over three machines: the cell's own nodes (the bridge,
# perception, the scene graph monitor and the policy runner) beside the arms and the camera,
# the learned services on a machine of their own (the one with a GPU), the planner, which
# calls them (learned_models: service), on a third. Discovery by static peers: every node and
# client lists the three addresses (ROS_STATIC_PEERS), no multicast needed. Each machine starts
# its own nodes, with the same file: `svip launch graphs/cell_hosts.yaml --host cell` (and
# `--host models`, `--host planner`, or the main job there: `--graph graphs/cell_hosts.yaml
# --host planner`). The README's "The graph across machines" says what else each machine needs;
# test/test_graph_hosts.py runs this file with each host a network namespace of one machine.
graph:
  name: cell-hosts
  on_node_exit: shutdown
  shutdown_timeout_s: 10.0
  discovery: static_peers
  # the clouds cross a network: socket buffers for a burst of them (README: large data)
  socket_buffer_mb: 4
hosts:
  cell: {address: 192.168.10.11}
  models: {address: 192.168.10.12}
  planner: {address: 192.168.10.13}
nodes:
  - name: sim_bridge
    module: svip_sim_bridge.bridge_node
    params: nodes/sim_bridge.yaml
    on_exit: restart
    host: cell
  - name: perception
    module: svip_perception.perception_node
    params: nodes/perception.yaml
    on_exit: restart
    host: cell
  - name: scene_graph_monitor
    module: svip_perception.scene_graph_monitor
    params: nodes/scene_graph_monitor.yaml
    on_exit: restart
    host: cell
  - name: policy_runner
    module: svip_policy.policy_runner
    params: nodes/policy_runner.yaml
    on_exit: restart
    host: cell
  - name: switching_conditions
    module: svip_policy.switching_condition_service
    params: nodes/switching_conditions.yaml
    on_exit: restart
    host: models
  - name: feasibility
    module: svip_policy.feasibility_service
    params: nodes/feasibility.yaml
    on_exit: restart
    host: models
  - name: planner
    module: svip_planner.planner_node
    params: nodes/planner.yaml
    parameters: {learned_models: service}
    on_exit: restart
    host: planner
