"""The operator's console in the browser (`svip console`): what the page shows, computed from
plain data (labelled clouds, object boxes, gripper centres, the arms posed by forward
kinematics, the plan and its progress, the scene graph), the controls' logic (goals checked as
typed, stop as a hold), bag replay, and the viser page that draws it. No ROS: the console node
(svip_planner.console_node) feeds it from the graph's topics and calls the graph for it."""
