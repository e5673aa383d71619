# The real ALOHA cell: the graph of cell.yaml with the MuJoCo bridge replaced by the cell adapter
# (svip_real_cell.adapter_node), which maps the puppet arms' Interbotix drivers, the RealSense top
# camera and the operator's segmentation model (config/real_cell.yaml; README, "The real cell")
# onto the interfaces the bridge serves, with the same command limits. The drivers and the
# segmentation model run beside this graph, started by their own launch files; the tests run it
# against a stand-in for them (svip_standin.aloha_driver, test/test_graph_real_cell.py).
# There is no referee: the real cell has no simulator to ask.
graph:
  name: aloha_real
  on_node_exit: shutdown
  shutdown_timeout_s: 10.0
nodes:
  - name: cell_adapter
    module: svip_real_cell.adapter_node
    params: nodes/cell_adapter.yaml
    on_exit: restart
  - name: perception
    module: svip_perception.perception_node
    params: nodes/perception.yaml
    on_exit: restart
  - name: scene_graph_monitor
    module: svip_perception.scene_graph_monitor
    params: nodes/scene_graph_monitor.yaml
    on_exit: restart
  - name: policy_runner
    module: svip_policy.policy_runner
    params: nodes/policy_runner.yaml
    on_exit: restart
  - name: switching_conditions
    module: svip_policy.switching_condition_service
    params: nodes/switching_conditions.yaml
    on_exit: restart
  - name: feasibility
    module: svip_policy.feasibility_service
    params: nodes/feasibility.yaml
    on_exit: restart
  - name: planner
    module: svip_planner.planner_node
    params: nodes/planner.yaml
    # the adapter's refusals (the bridge's are sim_bridge/rejected)
    parameters: {rejected_topic: cell_adapter/rejected}
    on_exit: restart
