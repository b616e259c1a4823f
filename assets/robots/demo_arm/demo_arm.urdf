<?xml version="1.0"?>
<!-- A 4-joint arm of primitive shapes (no meshes): the README's example of bringing one's own URDF + SRDF.
     Lengths in metres, angles in radians. -->
<robot name="demo_arm">
  <link name="base">
    <collision><origin xyz="0 0 0.05"/><geometry><cylinder radius="0.08" length="0.10"/></geometry></collision>
    <visual><origin xyz="0 0 0.05"/><geometry><cylinder radius="0.08" length="0.10"/></geometry></visual>
  </link>
  <link name="turret">
    <collision><origin xyz="0 0 0.05"/><geometry><cylinder radius="0.06" length="0.10"/></geometry></collision>
    <visual><origin xyz="0 0 0.05"/><geometry><cylinder radius="0.06" length="0.10"/></geometry></visual>
  </link>
  <link name="upper_arm">
    <collision><origin xyz="0 0 0.20"/><geometry><box size="0.06 0.06 0.40"/></geometry></collision>
    <visual><origin xyz="0 0 0.20"/><geometry><box size="0.06 0.06 0.40"/></geometry></visual>
  </link>
  <link name="forearm">
    <collision><origin xyz="0 0 0.175"/><geometry><box size="0.05 0.05 0.35"/></geometry></collision>
    <visual><origin xyz="0 0 0.175"/><geometry><box size="0.05 0.05 0.35"/></geometry></visual>
  </link>
  <link name="hand">
    <collision><origin xyz="0 0 0.05"/><geometry><box size="0.04 0.10 0.10"/></geometry></collision>
    <visual><origin xyz="0 0 0.05"/><geometry><box size="0.04 0.10 0.10"/></geometry></visual>
  </link>
  <link name="tool"/>
  <joint name="yaw" type="revolute">
    <parent link="base"/><child link="turret"/><origin xyz="0 0 0.10"/><axis xyz="0 0 1"/>
    <limit lower="-3.1" upper="3.1" effort="50" velocity="1.5"/>
  </joint>
  <joint name="shoulder" type="revolute">
    <parent link="turret"/><child link="upper_arm"/><origin xyz="0 0 0.10"/><axis xyz="0 1 0"/>
    <limit lower="-1.6" upper="1.6" effort="50" velocity="1.5"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="upper_arm"/><child link="forearm"/><origin xyz="0 0 0.40"/><axis xyz="0 1 0"/>
    <limit lower="-2.6" upper="2.6" effort="30" velocity="1.5"/>
  </joint>
  <joint name="wrist" type="revolute">
    <parent link="forearm"/><child link="hand"/><origin xyz="0 0 0.35"/><axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="10" velocity="2.0"/>
  </joint>
  <joint name="tool_joint" type="fixed">
    <parent link="hand"/><child link="tool"/><origin xyz="0 0 0.10"/>
  </joint>
</robot>
