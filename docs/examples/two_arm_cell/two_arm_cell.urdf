<?xml version="1.0"?>
<!-- Two 6-DoF arms of cylinders on a table, 0.7 m apart: the URDF a xacro of a lab cell
     expands to (docs/own-robot.md). Written for this example; its lengths are a UR5-sized arm's. -->
<robot name="two_arm_cell">
  <link name="table"/>
  <link name="left_base_link">
    <inertial><origin xyz="0 0 0.05"/><mass value="0.56"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.05"/><geometry><cylinder radius="0.07" length="0.1"/></geometry></visual>
    <collision><origin xyz="0 0 0.05"/><geometry><cylinder radius="0.07" length="0.1"/></geometry></collision>
  </link>
  <joint name="left_base_joint" type="fixed"><parent link="table"/><child link="left_base_link"/><origin xyz="0 0.35 0"/></joint>
  <link name="left_shoulder_link">
    <inertial><origin xyz="0 0 0.06"/><mass value="0.58"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.06"/><geometry><cylinder radius="0.06" length="0.12"/></geometry></visual>
    <collision><origin xyz="0 0 0.06"/><geometry><cylinder radius="0.06" length="0.12"/></geometry></collision>
  </link>
  <joint name="left_shoulder_pan_joint" type="revolute"><parent link="left_base_link"/><child link="left_shoulder_link"/><origin xyz="0 0 0.1"/><axis xyz="0 0 1"/><limit lower="-3.1416" upper="3.1416" effort="150" velocity="3.15"/></joint>
  <link name="left_upper_arm_link">
    <inertial><origin xyz="0 0 0.2"/><mass value="1.60"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.2"/><geometry><cylinder radius="0.05" length="0.4"/></geometry></visual>
    <collision><origin xyz="0 0 0.2"/><geometry><cylinder radius="0.05" length="0.4"/></geometry></collision>
  </link>
  <joint name="left_shoulder_lift_joint" type="revolute"><parent link="left_shoulder_link"/><child link="left_upper_arm_link"/><origin xyz="0 0 0.06"/><axis xyz="0 1 0"/><limit lower="-0.5" upper="2.5" effort="150" velocity="3.15"/></joint>
  <link name="left_forearm_link">
    <inertial><origin xyz="0 0 0.175"/><mass value="1.12"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.175"/><geometry><cylinder radius="0.04" length="0.35"/></geometry></visual>
    <collision><origin xyz="0 0 0.175"/><geometry><cylinder radius="0.04" length="0.35"/></geometry></collision>
  </link>
  <joint name="left_elbow_joint" type="revolute"><parent link="left_upper_arm_link"/><child link="left_forearm_link"/><origin xyz="0 0 0.4"/><axis xyz="0 1 0"/><limit lower="-2.8" upper="2.8" effort="150" velocity="3.15"/></joint>
  <link name="left_wrist_1_link">
    <inertial><origin xyz="0 0 0.04"/><mass value="0.50"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.04"/><geometry><cylinder radius="0.035" length="0.08"/></geometry></visual>
    <collision><origin xyz="0 0 0.04"/><geometry><cylinder radius="0.035" length="0.08"/></geometry></collision>
  </link>
  <joint name="left_wrist_1_joint" type="revolute"><parent link="left_forearm_link"/><child link="left_wrist_1_link"/><origin xyz="0 0 0.35"/><axis xyz="0 1 0"/><limit lower="-3.1416" upper="3.1416" effort="150" velocity="3.15"/></joint>
  <link name="left_wrist_2_link">
    <inertial><origin xyz="0 0 0.04"/><mass value="0.50"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.04"/><geometry><cylinder radius="0.035" length="0.08"/></geometry></visual>
    <collision><origin xyz="0 0 0.04"/><geometry><cylinder radius="0.035" length="0.08"/></geometry></collision>
  </link>
  <joint name="left_wrist_2_joint" type="revolute"><parent link="left_wrist_1_link"/><child link="left_wrist_2_link"/><origin xyz="0 0 0.08"/><axis xyz="0 0 1"/><limit lower="-3.1416" upper="3.1416" effort="150" velocity="3.15"/></joint>
  <link name="left_wrist_3_link">
    <inertial><origin xyz="0 0 0.02"/><mass value="0.50"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.02"/><geometry><cylinder radius="0.03" length="0.04"/></geometry></visual>
    <collision><origin xyz="0 0 0.02"/><geometry><cylinder radius="0.03" length="0.04"/></geometry></collision>
  </link>
  <joint name="left_wrist_3_joint" type="revolute"><parent link="left_wrist_2_link"/><child link="left_wrist_3_link"/><origin xyz="0 0 0.08"/><axis xyz="0 1 0"/><limit lower="-3.1416" upper="3.1416" effort="150" velocity="3.15"/></joint>
  <link name="left_tool0"/>
  <joint name="left_tool0_joint" type="fixed"><parent link="left_wrist_3_link"/><child link="left_tool0"/><origin xyz="0 0 0.04"/></joint>
  <link name="right_base_link">
    <inertial><origin xyz="0 0 0.05"/><mass value="0.56"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.05"/><geometry><cylinder radius="0.07" length="0.1"/></geometry></visual>
    <collision><origin xyz="0 0 0.05"/><geometry><cylinder radius="0.07" length="0.1"/></geometry></collision>
  </link>
  <joint name="right_base_joint" type="fixed"><parent link="table"/><child link="right_base_link"/><origin xyz="0 -0.35 0"/></joint>
  <link name="right_shoulder_link">
    <inertial><origin xyz="0 0 0.06"/><mass value="0.58"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.06"/><geometry><cylinder radius="0.06" length="0.12"/></geometry></visual>
    <collision><origin xyz="0 0 0.06"/><geometry><cylinder radius="0.06" length="0.12"/></geometry></collision>
  </link>
  <joint name="right_shoulder_pan_joint" type="revolute"><parent link="right_base_link"/><child link="right_shoulder_link"/><origin xyz="0 0 0.1"/><axis xyz="0 0 1"/><limit lower="-3.1416" upper="3.1416" effort="150" velocity="3.15"/></joint>
  <link name="right_upper_arm_link">
    <inertial><origin xyz="0 0 0.2"/><mass value="1.60"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.2"/><geometry><cylinder radius="0.05" length="0.4"/></geometry></visual>
    <collision><origin xyz="0 0 0.2"/><geometry><cylinder radius="0.05" length="0.4"/></geometry></collision>
  </link>
  <joint name="right_shoulder_lift_joint" type="revolute"><parent link="right_shoulder_link"/><child link="right_upper_arm_link"/><origin xyz="0 0 0.06"/><axis xyz="0 1 0"/><limit lower="-0.5" upper="2.5" effort="150" velocity="3.15"/></joint>
  <link name="right_forearm_link">
    <inertial><origin xyz="0 0 0.175"/><mass value="1.12"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.175"/><geometry><cylinder radius="0.04" length="0.35"/></geometry></visual>
    <collision><origin xyz="0 0 0.175"/><geometry><cylinder radius="0.04" length="0.35"/></geometry></collision>
  </link>
  <joint name="right_elbow_joint" type="revolute"><parent link="right_upper_arm_link"/><child link="right_forearm_link"/><origin xyz="0 0 0.4"/><axis xyz="0 1 0"/><limit lower="-2.8" upper="2.8" effort="150" velocity="3.15"/></joint>
  <link name="right_wrist_1_link">
    <inertial><origin xyz="0 0 0.04"/><mass value="0.50"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.04"/><geometry><cylinder radius="0.035" length="0.08"/></geometry></visual>
    <collision><origin xyz="0 0 0.04"/><geometry><cylinder radius="0.035" length="0.08"/></geometry></collision>
  </link>
  <joint name="right_wrist_1_joint" type="revolute"><parent link="right_forearm_link"/><child link="right_wrist_1_link"/><origin xyz="0 0 0.35"/><axis xyz="0 1 0"/><limit lower="-3.1416" upper="3.1416" effort="150" velocity="3.15"/></joint>
  <link name="right_wrist_2_link">
    <inertial><origin xyz="0 0 0.04"/><mass value="0.50"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.04"/><geometry><cylinder radius="0.035" length="0.08"/></geometry></visual>
    <collision><origin xyz="0 0 0.04"/><geometry><cylinder radius="0.035" length="0.08"/></geometry></collision>
  </link>
  <joint name="right_wrist_2_joint" type="revolute"><parent link="right_wrist_1_link"/><child link="right_wrist_2_link"/><origin xyz="0 0 0.08"/><axis xyz="0 0 1"/><limit lower="-3.1416" upper="3.1416" effort="150" velocity="3.15"/></joint>
  <link name="right_wrist_3_link">
    <inertial><origin xyz="0 0 0.02"/><mass value="0.50"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.02"/><geometry><cylinder radius="0.03" length="0.04"/></geometry></visual>
    <collision><origin xyz="0 0 0.02"/><geometry><cylinder radius="0.03" length="0.04"/></geometry></collision>
  </link>
  <joint name="right_wrist_3_joint" type="revolute"><parent link="right_wrist_2_link"/><child link="right_wrist_3_link"/><origin xyz="0 0 0.08"/><axis xyz="0 1 0"/><limit lower="-3.1416" upper="3.1416" effort="150" velocity="3.15"/></joint>
  <link name="right_tool0"/>
  <joint name="right_tool0_joint" type="fixed"><parent link="right_wrist_3_link"/><child link="right_tool0"/><origin xyz="0 0 0.04"/></joint>
</robot>
