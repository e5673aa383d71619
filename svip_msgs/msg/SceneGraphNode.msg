# One entity of a scene graph: a gripper (H), a region (R) or an object (O).
uint8 GRIPPER=0
uint8 REGION=1
uint8 OBJECT=2

string name
uint8 kind
# Centre as perceived (p_H for grippers, p_O for objects; region centre for regions), in header.frame_id.
geometry_msgs/Point position
