# The console node (svip_planner.console_node, node `console`): the operator's console page in
# the browser over the running graph (`svip console`; the page's settings: config/console.yaml).
/**:
  ros__parameters:
    settings: console.yaml          # the page's settings (under config/)
    port: -1                        # the page's port; -1: console.yaml's, 0: any free one
    task: ""                        # the bridge's task, whose setups the reset offers; "": the first
    setup: id                       # the setup the reset shows first
    seed: 0                         # planner and policy seed of Plan and Execute
    planner_config: planner.yaml    # the planner's YAML: the domain goals are checked against, the default goal
    skills: [""]                    # the skills planned with; [""]: planner_config's (as the planner's parameter)
    regions: [""]                   # named table regions goals may use, as the planner's parameter
    service_timeout_s: 20.0         # wall seconds to wait for a service or action server and a reply
    plan_timeout_s: 120.0           # wall seconds to wait for plan_task's reply
    rejected_topic: sim_bridge/rejected  # where the cell reports a refused hold (the real cell's adapter: cell_adapter/rejected)
    bridge: sim_bridge              # the cell's node, watched by its /<bridge>/alive (the real cell's adapter: cell_adapter)
