# One sample of the switching-condition generators for a skill.
# q = <q_pre, q_eff>: joint configurations of both arms at the start and end of the skill
# (left 6, right 6), and one object-centric trajectory per contacted object. q_pre and q_eff
# are empty in the reply to a SAMPLE_TAU request, trajectories in the reply to a SAMPLE_Q one
# (GetSwitchingCondition's variables).
float64[] q_pre
float64[] q_eff
ObjectTrajectory[] trajectories
