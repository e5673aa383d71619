# The simulated cell: the MuJoCo bridge, perception, the scene graph monitor, the learned
# policy runner, the learned services (get_switching_condition, check_feasibility: the
# planner's streams call them when config/nodes/planner.yaml's learned_models is `service`)
# and the planner (plan_task, execute_plan). Every node is restarted when it dies: the
# planner replans past a lost runner or monitor and past a bridge that came back with the cell's
# state (svip_planner.ros_cell); a session sends its goal again to a restarted planner
# (svip_planner.session).
graph:
  name: cell
  on_node_exit: shutdown
  shutdown_timeout_s: 10.0
nodes:
  - name: sim_bridge
    module: svip_sim_bridge.bridge_node
    params: nodes/sim_bridge.yaml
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
    on_exit: restart
