<?xml version="1.0"?>
<!-- A vertical planar two-link arm with closed-form dynamics, shipped as a reference problem.
     Both joints rotate about y; the links are uniform rods along their local x axis:
       l1 = 1.0 m, m1 = 2.0 kg, centre of mass at l1/2, I1 = m1 l1^2/12 about y and z;
       l2 = 0.8 m, m2 = 1.5 kg, centre of mass at l2/2, I2 = m2 l2^2/12 about y and z.
     Every rod also carries a small axial inertia (1e-4 kg m^2) so that its inertia is
     positive definite. tests/closed_form.py holds M, C and g in closed form. -->
<robot name="planar_2link">
  <link name="base_link"/>
  <link name="link1">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.16666666666666666" iyz="0" izz="0.16666666666666666"/>
    </inertial>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="0.4 0 0" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.08" iyz="0" izz="0.08"/>
    </inertial>
  </link>
  <link name="tool0"/>
  <joint name="shoulder" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14159265358979" upper="3.14159265358979" velocity="2.0" effort="100"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" velocity="3.0" effort="50"/>
  </joint>
  <joint name="tool_joint" type="fixed">
    <parent link="link2"/>
    <child link="tool0"/>
    <origin xyz="0.8 0 0" rpy="0 0 0"/>
  </joint>
</robot>
