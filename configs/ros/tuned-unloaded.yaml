# The coursework's ros_control controller file (seed Figure 15's layout),
# filled with gains tuned by `armctl tune` on the armhil plant (payload
# 0.01 kg, spec seed). armhil loads it with
# `armctl gains load-ros FILE`. Scored with armhil's gravity compensation
# on; ros_control has none: the report's side by side
# has every joint with it off as well.
DESE3R:
  joint_state_controller:
    type: joint_state_controller/JointStateController
    publish_rate: 50
  joint_0_position_controller:
    type: effort_controllers/JointPositionController
    joint: joint_0
    pid: {p: 1770.0, i: 0.0, d: 189.0}
  joint_1_position_controller:
    type: effort_controllers/JointPositionController
    joint: joint_1
    pid: {p: 20000.0, i: 342.0, d: 388.0, i_clamp: 2.41}
  joint_2_position_controller:
    type: effort_controllers/JointPositionController
    joint: joint_2
    pid: {p: 7290.0, i: 0.0, d: 181.0}
