# The coursework's ros_control controller file (seed Figure 15's layout),
# filled with gains tuned by `armctl tune` on the armhil plant (payload
# 30 kg, spec seed). armhil loads it with
# `armctl gains load-ros FILE`. Scored with armhil's gravity compensation
# on (joint 0) and both (joints 1, 2); ros_control has none: the report's side by side
# has every joint with it off as well.
DESE3R:
  joint_state_controller:
    type: joint_state_controller/JointStateController
    publish_rate: 50
  joint_0_position_controller:
    type: effort_controllers/JointPositionController
    joint: joint_0
    pid: {p: 15400.0, i: 0.0, d: 2210.0}
  joint_1_position_controller:
    type: effort_controllers/JointPositionController
    joint: joint_1
    pid: {p: 13800.0, i: 1380.0, d: 1210.0, i_clamp: 914.0}
  joint_2_position_controller:
    type: effort_controllers/JointPositionController
    joint: joint_2
    pid: {p: 3230.0, i: 0.0, d: 869.0}
