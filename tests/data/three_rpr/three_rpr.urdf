<?xml version="1.0"?>
<!-- A planar 3-RPR parallel manipulator (horizontal plane, z up); test data written
     by make_three_rpr.py (same folder), which describes the geometry. -->
<robot name="three_rpr">
  <link name="base"/>
  <joint name="base_rev_1" type="revolute">
    <parent link="base"/>
    <child link="cylinder_1"/>
    <origin xyz="3.061616997868383e-17 0.5 0" rpy="0 0 -1.8674340233515248"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5" upper="1.5" effort="0" velocity="10"/>
  </joint>
  <link name="cylinder_1">
    <inertial>
      <origin xyz="0.1 0.0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.0105" iyz="0" izz="0.0105"/>
    </inertial>
  </link>
  <joint name="leg_1" type="prismatic">
    <parent link="cylinder_1"/>
    <child link="rod_1"/>
    <origin xyz="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.1" upper="0.1" effort="500" velocity="0.5"/>
  </joint>
  <link name="rod_1">
    <inertial>
      <origin xyz="0.3444097208657795 0.0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0083" iyz="0" izz="0.0083"/>
    </inertial>
  </link>
  <joint name="platform_rev_1" type="revolute">
    <parent link="rod_1"/>
    <child link="platform"/>
    <origin xyz="0.44440972086577946 0 0" rpy="0 0 1.8674340233515248"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5" upper="1.5" effort="0" velocity="10"/>
  </joint>
  <link name="platform">
    <inertial>
      <origin xyz="0.1299038105676658 -0.07499999999999998 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.004" ixy="0" ixz="0" iyy="0.004" iyz="0" izz="0.0075"/>
    </inertial>
  </link>
  <joint name="platform_center_joint" type="fixed">
    <parent link="platform"/>
    <child link="platform_center"/>
    <origin xyz="0.1299038105676658 -0.07499999999999998 0"/>
  </joint>
  <link name="platform_center"/>
  <joint name="base_rev_2" type="revolute">
    <parent link="base"/>
    <child link="cylinder_2"/>
    <origin xyz="-0.4330127018922193 -0.25000000000000006 0" rpy="0 0 0.2269610790416709"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5" upper="1.5" effort="0" velocity="10"/>
  </joint>
  <link name="cylinder_2">
    <inertial>
      <origin xyz="0.1 0.0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.0105" iyz="0" izz="0.0105"/>
    </inertial>
  </link>
  <joint name="leg_2" type="prismatic">
    <parent link="cylinder_2"/>
    <child link="rod_2"/>
    <origin xyz="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.1" upper="0.1" effort="500" velocity="0.5"/>
  </joint>
  <link name="rod_2">
    <inertial>
      <origin xyz="0.34440972086577937 0.0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0083" iyz="0" izz="0.0083"/>
    </inertial>
  </link>
  <joint name="base_rev_3" type="revolute">
    <parent link="base"/>
    <child link="cylinder_3"/>
    <origin xyz="0.4330127018922192 -0.2500000000000002 0" rpy="0 0 2.3213561814348656"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5" upper="1.5" effort="0" velocity="10"/>
  </joint>
  <link name="cylinder_3">
    <inertial>
      <origin xyz="0.1 0.0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.0105" iyz="0" izz="0.0105"/>
    </inertial>
  </link>
  <joint name="leg_3" type="prismatic">
    <parent link="cylinder_3"/>
    <child link="rod_3"/>
    <origin xyz="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.1" upper="0.1" effort="500" velocity="0.5"/>
  </joint>
  <link name="rod_3">
    <inertial>
      <origin xyz="0.3444097208657795 0.0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0083" iyz="0" izz="0.0083"/>
    </inertial>
  </link>
  <loop name="platform_rev_2" type="revolute">
    <predecessor link="rod_2"><origin xyz="0.4444097208657794 0 0"/></predecessor>
    <successor link="platform"><origin xyz="0.12990381056766578 -0.22499999999999998 0"/></successor>
    <axis xyz="0 0 1"/>
  </loop>
  <loop name="platform_rev_3" type="revolute">
    <predecessor link="rod_3"><origin xyz="0.44440972086577946 0 0"/></predecessor>
    <successor link="platform"><origin xyz="0.2598076211353316 0.0 0"/></successor>
    <axis xyz="0 0 1"/>
  </loop>
  <transmission name="leg_1_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="leg_1"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="motor_1"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="leg_2_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="leg_2"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="motor_2"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="leg_3_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="leg_3"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="motor_3"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <task frame="platform_center" coordinates="x y rz"/>
</robot>
