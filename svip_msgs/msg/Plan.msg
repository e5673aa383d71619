std_msgs/Header header
string goal
PlanStep[] steps
# Wall time spent planning, seconds.
float64 planning_time
