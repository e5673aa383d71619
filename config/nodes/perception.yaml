# The perception node (svip_perception.perception_node).
/**:
  ros__parameters:
    config: perception.yaml   # camera, labels, cloud filtering (under config/)
    depth_scale: 0.001        # metres per 16UC1 depth unit
