# The hand from in front of the wall to beyond it (rad).
group_name: arm
start_state:
  joint_state:
    name: [yaw, shoulder, elbow, wrist]
    position: [0.0, 0.6, 1.2, 0.9]
goal_constraints:
  - joint_constraints:
      - {joint_name: yaw, position: 0.0}
      - {joint_name: shoulder, position: 1.2}
      - {joint_name: elbow, position: 0.6}
      - {joint_name: wrist, position: 1.0}
