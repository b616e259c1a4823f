# A MoveIt PlanningScene in MotionBenchMaker's layout (scene0001.yaml + request0001.yaml) for the demo arm, an
# arm no importer knows: give its URDF and SRDF (README, "MoveIt problems of your own arm").
name: wall
robot_model_name: demo_arm
fixed_frame_transforms:
  - header: {frame_id: world}
    child_frame_id: base
    transform: {translation: [0, 0, 0], rotation: [0, 0, 0, 1]}
robot_state:
  joint_state:
    name: [yaw, shoulder, elbow, wrist]
    position: [0, 0, 0, 0]
allowed_collision_matrix:  # true: the pair is not checked (here the SRDF's own choice, repeated)
  entry_names: [hand, upper_arm]
  entry_values:
    - [false, true]
    - [true, false]
world:
  collision_objects:
    - id: wall
      header: {frame_id: world}
      primitives:
        - type: box
          dimensions: [0.04, 0.50, 0.25]
      primitive_poses:
        - position: [0.45, 0.0, 0.125]
          orientation: [0, 0, 0, 1]
