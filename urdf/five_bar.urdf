<?xml version="1.0"?>
<!-- Planar five-bar linkage in the vertical x-z plane (gravity along -z acts
     in the plane of motion). Two actuated revolute joints at the base,
     one revolute cut joint at the tip (URDF+ <loop>). Generated geometry:
     base joints at x = -/+0.05, proximal links 0.12 m, distal links 0.16 m;
     neutral (all joints 0): proximal links at 120 deg / 60 deg from +x,
     tip at (0, 0, 0.220113) m. See urdf/README.md. -->
<robot name="five_bar">
  <link name="base"/>
  <joint name="motor_1" type="revolute">
    <parent link="base"/>
    <child link="proximal_1"/>
    <origin xyz="-0.05 0 0" rpy="0 -2.0943951023931953 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.0" upper="3.0" effort="20" velocity="20"/>
  </joint>
  <link name="proximal_1">
    <inertial>
      <origin xyz="0.06 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="1.3333333333333335e-05" ixy="0" ixz="0" iyy="0.0002466666666666667" iyz="0" izz="0.0002466666666666667"/>
    </inertial>
  </link>
  <joint name="elbow_1" type="revolute">
    <parent link="proximal_1"/>
    <child link="distal_1"/>
    <origin xyz="0.12 0 0" rpy="0 1.2816395410245343 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.0" upper="3.0" effort="20" velocity="20"/>
  </joint>
  <link name="distal_1">
    <inertial>
      <origin xyz="0.08 0 0"/>
      <mass value="0.15"/>
      <inertia ixx="1e-05" ixy="0" ixz="0" iyy="0.00032500000000000004" iyz="0" izz="0.00032500000000000004"/>
    </inertial>
  </link>
  <joint name="tip_1_joint" type="fixed">
    <parent link="distal_1"/>
    <child link="tip_1"/>
    <origin xyz="0.16 0 0"/>
  </joint>
  <link name="tip_1"/>
  <joint name="motor_2" type="revolute">
    <parent link="base"/>
    <child link="proximal_2"/>
    <origin xyz="0.05 0 0" rpy="0 -1.0471975511965976 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.0" upper="3.0" effort="20" velocity="20"/>
  </joint>
  <link name="proximal_2">
    <inertial>
      <origin xyz="0.06 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="1.3333333333333335e-05" ixy="0" ixz="0" iyy="0.0002466666666666667" iyz="0" izz="0.0002466666666666667"/>
    </inertial>
  </link>
  <joint name="elbow_2" type="revolute">
    <parent link="proximal_2"/>
    <child link="distal_2"/>
    <origin xyz="0.12 0 0" rpy="0 -1.2816395410245345 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.0" upper="3.0" effort="20" velocity="20"/>
  </joint>
  <link name="distal_2">
    <inertial>
      <origin xyz="0.08 0 0"/>
      <mass value="0.15"/>
      <inertia ixx="1e-05" ixy="0" ixz="0" iyy="0.00032500000000000004" iyz="0" izz="0.00032500000000000004"/>
    </inertial>
  </link>
  <joint name="tip_2_joint" type="fixed">
    <parent link="distal_2"/>
    <child link="tip_2"/>
    <origin xyz="0.16 0 0"/>
  </joint>
  <link name="tip_2"/>

  <loop name="tip" type="revolute">
    <predecessor link="distal_2"><origin xyz="0.16 0 0"/></predecessor>
    <successor link="distal_1"><origin xyz="0.16 0 0"/></successor>
    <axis xyz="0 1 0"/>
  </loop>
  <transmission name="motor_1_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="motor_1"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="motor_1_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="motor_2_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="motor_2"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="motor_2_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>

  <task frame="tip_1" coordinates="x z"/>
</robot>
