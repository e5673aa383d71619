# The simulated cell: the MuJoCo bridge and perception (grows with the planner and policies).
graph:
  name: cell
  on_node_exit: shutdown
  shutdown_timeout_s: 10.0
nodes:
  - name: sim_bridge
    module: svip_sim_bridge.bridge_node
    params: nodes/sim_bridge.yaml
  - name: perception
    module: svip_perception.perception_node
    params: nodes/perception.yaml
    on_exit: restart
  - name: scene_graph_monitor
    module: svip_perception.scene_graph_monitor
    params: nodes/scene_graph_monitor.yaml
    on_exit: restart
