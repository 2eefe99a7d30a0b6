<?xml version="1.0"?>
<!-- rtobd: a 3-DOF surgical master arm (turret yaw, shoulder pitch, elbow pitch, with a
     handle welded to the forearm by a fixed joint). About 2 kg moving, in the range of
     surgical haptic masters; each inertia is that of a solid box of the link's size
     (box formulas). z up, x forward at q = 0. -->
<robot name="rtobd_master_3dof">
  <!-- fixed base (not part of the model) -->
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass value="2.5"/>
      <inertia ixx="0.0104167" ixy="0" ixz="0" iyy="0.0104167" iyz="0" izz="0.0166667"/>
    </inertial>
  </link>
  <joint name="yaw" type="revolute">
    <parent link="base_link"/>
    <child link="turret"/>
    <origin xyz="0 0 0.12" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.4" upper="1.4" effort="4" velocity="3"/>
  </joint>
  <link name="turret">
    <inertial>
      <origin xyz="0.005 0 0.035" rpy="0 0 0"/>
      <mass value="0.9"/>
      <inertia ixx="0.0013575" ixy="0" ixz="0" iyy="0.0013575" iyz="0" izz="0.0015"/>
    </inertial>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="turret"/>
    <child link="upper_arm"/>
    <origin xyz="0 0 0.08" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1" upper="1.2" effort="6" velocity="3"/>
  </joint>
  <link name="upper_arm">
    <inertial>
      <origin xyz="0.14 0 0.004" rpy="0 0 0"/>
      <mass value="0.6"/>
      <inertia ixx="0.000125" ixy="0" ixz="0" iyy="0.003965" iyz="0" izz="0.004"/>
    </inertial>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="upper_arm"/>
    <child link="forearm"/>
    <origin xyz="0.28 0 0" rpy="0 0.35 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.6" upper="2" effort="3" velocity="3"/>
  </joint>
  <link name="forearm">
    <inertial>
      <origin xyz="0.15 0.002 0" rpy="0 0 0"/>
      <mass value="0.35"/>
      <inertia ixx="5.25e-05" ixy="0" ixz="0" iyy="0.00265125" iyz="0" izz="0.00265125"/>
    </inertial>
  </link>
  <joint name="handle_mount" type="fixed">
    <parent link="forearm"/>
    <child link="handle"/>
    <origin xyz="0.3 0 0" rpy="0 1.5708 0"/>
  </joint>
  <!-- the surgeon's handle and gimbal, welded (its own joints are passive here) -->
  <link name="handle">
    <inertial>
      <origin xyz="0 0 0.03" rpy="0 0 0.5"/>
      <mass value="0.15"/>
      <inertia ixx="8.5e-05" ixy="0" ixz="0" iyy="9.125e-05" iyz="0" izz="1.625e-05"/>
    </inertial>
  </link>
</robot>
