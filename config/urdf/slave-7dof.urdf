<?xml version="1.0"?>
<!-- rtobd: a 7-DOF surgical slave arm (anthropomorphic, alternating axes as in medical
     lightweight arms), with the instrument adapter welded to the flange. About 7.5 kg
     moving; each inertia is that of a solid box of the link's size. Link frames follow the modified-DH-style URDF layout: each joint axis is z of
     its frame, successive frames turned by +-90 deg about x. z up at the base. -->
<robot name="rtobd_slave_7dof">
  <!-- fixed base (not part of the model) -->
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.06" rpy="0 0 0"/>
      <mass value="4"/>
      <inertia ixx="0.0156" ixy="0" ixz="0" iyy="0.0156" iyz="0" izz="0.0216"/>
    </inertial>
  </link>
  <!-- mounting plate welded to the base (dropped with it) -->
  <link name="mount">
    <inertial>
      <origin xyz="0 0 0.01" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.00037" ixy="0" ixz="0" iyy="0.00037" iyz="0" izz="0.00072"/>
    </inertial>
  </link>
  <joint name="mount_plate" type="fixed">
    <parent link="base_link"/>
    <child link="mount"/>
    <origin xyz="0 0 0.12" rpy="0 0 0"/>
  </joint>
  <joint name="j1" type="revolute">
    <parent link="mount"/>
    <child link="link1"/>
    <origin xyz="0 0 0.02" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="40" velocity="2"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0 -0.02 0.12" rpy="0 0 0"/>
      <mass value="1.8"/>
      <inertia ixx="0.01014" ixy="0" ixz="0" iyy="0.01014" iyz="0" izz="0.003"/>
    </inertial>
  </link>
  <joint name="j2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 0.22" rpy="-1.5708 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.8" upper="1.8" effort="40" velocity="2"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0 -0.09 0.02" rpy="0.05 0 0"/>
      <mass value="1.6"/>
      <inertia ixx="0.00753333" ixy="0" ixz="0" iyy="0.00216" iyz="0" izz="0.00753333"/>
    </inertial>
  </link>
  <joint name="j3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0 -0.28 0" rpy="1.5708 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="20" velocity="2.5"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0.01 0.015 0.09" rpy="0 0 0.2"/>
      <mass value="1.2"/>
      <inertia ixx="0.00464" ixy="0" ixz="0" iyy="0.00464" iyz="0" izz="0.00128"/>
    </inertial>
  </link>
  <joint name="j4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0.02 0 0.18" rpy="1.5708 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="20" velocity="2.5"/>
  </joint>
  <link name="link4">
    <inertial>
      <origin xyz="-0.01 0.06 0.015" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="0.00254167" ixy="0" ixz="0" iyy="0.000816667" iyz="0" izz="0.00254167"/>
    </inertial>
  </link>
  <joint name="j5" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="-0.02 0.24 0" rpy="-1.5708 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="8" velocity="3"/>
  </joint>
  <link name="link5">
    <inertial>
      <origin xyz="0 0.01 0.08" rpy="0 0.1 0"/>
      <mass value="0.7"/>
      <inertia ixx="0.0021" ixy="0" ixz="0" iyy="0.0021" iyz="0" izz="0.00042"/>
    </inertial>
  </link>
  <joint name="j6" type="revolute">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0 0 0.16" rpy="1.5708 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.7" upper="1.7" effort="8" velocity="3"/>
  </joint>
  <link name="link6">
    <inertial>
      <origin xyz="0 0.02 0.01" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.000354167" ixy="0" ixz="0" iyy="0.0003" iyz="0" izz="0.000354167"/>
    </inertial>
  </link>
  <joint name="j7" type="revolute">
    <parent link="link6"/>
    <child link="link7"/>
    <origin xyz="0 0.06 0" rpy="-1.5708 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="4" velocity="3.5"/>
  </joint>
  <link name="link7">
    <inertial>
      <origin xyz="0 0 0.02" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.0001025" ixy="0" ixz="0" iyy="0.0001025" iyz="0" izz="0.000125"/>
    </inertial>
  </link>
  <joint name="instrument_adapter" type="fixed">
    <parent link="link7"/>
    <child link="adapter"/>
    <origin xyz="0 0 0.04" rpy="0 0 0.7854"/>
  </joint>
  <!-- sterile adapter and instrument drive, welded to the flange -->
  <link name="adapter">
    <inertial>
      <origin xyz="0 0.005 0.05" rpy="0 0 0"/>
      <mass value="0.4"/>
      <inertia ixx="0.000563333" ixy="1e-05" ixz="0" iyy="0.000563333" iyz="0" izz="0.000166667"/>
    </inertial>
  </link>
  <joint name="tool_tip" type="fixed">
    <parent link="adapter"/>
    <child link="tool_tip"/>
    <origin xyz="0 0 0.12" rpy="0 0 0"/>
  </joint>
  <!-- instrument tip frame (massless) -->
  <link name="tool_tip"/>
</robot>
