# The coursework's ros_control controller file (seed Figure 15's layout),
# filled with the seed's hand-tuned unloaded gains (Table 3). armhil reads it
# with `armctl gains load-ros configs/ros/controller_settings.yaml`; the ROS
# set-up reads it as it always did. A controller without i_clamp has its
# integral switched off (ros_control's control_toolbox::Pid), so joint 1's
# clamp is set here, as configs/gains/seed-unloaded.toml does.
DESE3R:
  joint_state_controller:
    type: joint_state_controller/JointStateController
    publish_rate: 50
  joint_0_position_controller:
    type: effort_controllers/JointPositionController
    joint: joint_0
    pid: {p: 200.0, i: 0.0, d: 400.0}
  joint_1_position_controller:
    type: effort_controllers/JointPositionController
    joint: joint_1
    pid: {p: 1600.0, i: 400.0, d: 800.0, i_clamp: 100.0}
  joint_2_position_controller:
    type: effort_controllers/JointPositionController
    joint: joint_2
    pid: {p: 1000.0, i: 0.0, d: 500.0}
