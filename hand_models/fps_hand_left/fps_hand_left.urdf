<?xml version="1.0" encoding="utf-8"?>
<robot name="fps_hand_left">
  <!-- Generated from hand.toml by `handmap models build fps_hand_left`: do not edit, regenerate. -->
  <material name="metal">
    <color rgba="0.7 0.72 0.75 1.0" />
  </material>
  <material name="dark">
    <color rgba="0.12 0.12 0.14 1.0" />
  </material>
  <link name="palm">
    <inertial>
      <origin xyz="-0.0090362 0.0033146 0.0032162" rpy="0.0 0.0 0.0" />
      <mass value="0.349652" />
      <inertia ixx="0.000177634" ixy="-3.53e-06" ixz="4.581e-06" iyy="0.000498873" iyz="-1.1704e-05" izz="0.000629716" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <mesh filename="assets/palm.stl" />
      </geometry>
      <material name="metal" />
    </visual>
    <collision>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <mesh filename="assets/palm.stl" />
      </geometry>
    </collision>
  </link>
  <joint name="thumb_abd" type="revolute">
    <origin xyz="-0.02 0.032 0.015" rpy="-2.0943951023931957 -0.17453292519943295 0.6981317007977318" />
    <parent link="palm" />
    <child link="thumb_knuckle" />
    <axis xyz="0 0 1" />
    <limit lower="-0.3490658503988659" upper="0.3490658503988659" effort="2.878" velocity="18.12" />
  </joint>
  <link name="thumb_knuckle">
    <inertial>
      <origin xyz="0.005 0.0 0.0" rpy="0.0 0.0 0.0" />
      <mass value="0.00493689" />
      <inertia ixx="1.8227e-07" ixy="0.0" ixz="0.0" iyy="1.98001e-07" iyz="0.0" izz="1.97992e-07" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <mesh filename="assets/thumb_knuckle.stl" />
      </geometry>
      <material name="metal" />
    </visual>
    <visual name="thumb_knuckle_axle">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <cylinder radius="0.00693" length="0.02268" />
      </geometry>
      <material name="dark" />
    </visual>
  </link>
  <joint name="thumb_mcp" type="revolute">
    <origin xyz="0.01 0.0 0.0" rpy="1.5707963267948966 0.0 0.0" />
    <parent link="thumb_knuckle" />
    <child link="thumb_proximal" />
    <axis xyz="0 0 1" />
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="11.43" velocity="81.52" />
  </joint>
  <link name="thumb_proximal">
    <inertial>
      <origin xyz="0.0275 0.0 0.0" rpy="0.0 0.0 0.0" />
      <mass value="0.0302922" />
      <inertia ixx="1.8112e-06" ixy="0.0" ixz="0.0" iyy="1.07494e-05" iyz="0.0" izz="1.07486e-05" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <mesh filename="assets/thumb_proximal.stl" />
      </geometry>
      <material name="metal" />
    </visual>
    <visual name="thumb_proximal_axle">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <cylinder radius="0.00693" length="0.02475" />
      </geometry>
      <material name="dark" />
    </visual>
    <collision>
      <origin xyz="0.0275 0.0 0.0" rpy="0.0 1.5707963267948966 0.0" />
      <geometry>
        <cylinder radius="0.0099" length="0.055" />
      </geometry>
    </collision>
  </link>
  <joint name="thumb_pip" type="revolute">
    <origin xyz="0.055 0.0 0.0" rpy="0.0 0.0 0.0" />
    <parent link="thumb_proximal" />
    <child link="thumb_medial" />
    <axis xyz="0 0 1" />
    <limit lower="-0.6283185307179586" upper="0.5410520681182421" effort="2.538" velocity="30.34" />
  </joint>
  <link name="thumb_medial">
    <inertial>
      <origin xyz="0.019 0.0 0.0" rpy="0.0 0.0 0.0" />
      <mass value="0.0197231" />
      <inertia ixx="1.05875e-06" ixy="0.0" ixz="0.0" iyy="3.87296e-06" iyz="0.0" izz="3.87255e-06" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <mesh filename="assets/thumb_medial.stl" />
      </geometry>
      <material name="metal" />
    </visual>
    <visual name="thumb_medial_axle">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <cylinder radius="0.0065835" length="0.0235124" />
      </geometry>
      <material name="dark" />
    </visual>
    <collision>
      <origin xyz="0.019 0.0 0.0" rpy="0.0 1.5707963267948966 0.0" />
      <geometry>
        <cylinder radius="0.009405" length="0.038" />
      </geometry>
    </collision>
  </link>
  <joint name="thumb_dip" type="revolute">
    <origin xyz="0.038 0.0 0.0" rpy="0.0 0.0 0.0" />
    <parent link="thumb_medial" />
    <child link="thumb_distal" />
    <axis xyz="0 0 1" />
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="6.08" velocity="81.52" />
  </joint>
  <link name="thumb_distal">
    <inertial>
      <origin xyz="0.0109952 0.0 0.0" rpy="0.0 0.0 0.0" />
      <mass value="0.0112564" />
      <inertia ixx="5.3654e-07" ixy="0.0" ixz="0.0" iyy="1.04499e-06" iyz="0.0" izz="1.04485e-06" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <mesh filename="assets/thumb_distal.stl" />
      </geometry>
      <material name="metal" />
    </visual>
    <visual name="thumb_distal_axle">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <cylinder radius="0.006237" length="0.022275" />
      </geometry>
      <material name="dark" />
    </visual>
    <collision>
      <origin xyz="0.008545 0.0 0.0" rpy="0.0 1.5707963267948966 0.0" />
      <geometry>
        <cylinder radius="0.00891" length="0.01709" />
      </geometry>
    </collision>
  </link>
  <joint name="thumb_tip_joint" type="fixed">
    <origin xyz="0.026 0.0 0.0" rpy="0.0 0.0 0.0" />
    <parent link="thumb_distal" />
    <child link="thumb_tip" />
  </joint>
  <link name="thumb_tip" />
  <joint name="index_abd" type="revolute">
    <origin xyz="0.05 0.03 0.0" rpy="3.141592653589793 0.0 0.0" />
    <parent link="palm" />
    <child link="index_knuckle" />
    <axis xyz="0 0 1" />
    <limit lower="-0.3490658503988659" upper="0.3490658503988659" effort="2.302" velocity="18.12" />
  </joint>
  <link name="index_knuckle">
    <inertial>
      <origin xyz="0.004 0.0 0.0" rpy="0.0 0.0 0.0" />
      <mass value="0.0034288" />
      <inertia ixx="1.04163e-07" ixy="0.0" ixz="0.0" iyy="1.04754e-07" iyz="0.0" izz="1.04753e-07" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <mesh filename="assets/index_knuckle.stl" />
      </geometry>
      <material name="metal" />
    </visual>
    <visual name="index_knuckle_axle">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <cylinder radius="0.0063" length="0.02268" />
      </geometry>
      <material name="dark" />
    </visual>
  </link>
  <joint name="index_mcp" type="revolute">
    <origin xyz="0.008 0.0 0.0" rpy="1.5707963267948966 0.0 0.0" />
    <parent link="index_knuckle" />
    <child link="index_proximal" />
    <axis xyz="0 0 1" />
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="9.515" velocity="81.52" />
  </joint>
  <link name="index_proximal">
    <inertial>
      <origin xyz="0.025 0.0 0.0" rpy="0.0 0.0 0.0" />
      <mass value="0.022759" />
      <inertia ixx="1.12462e-06" ixy="0.0" ixz="0.0" iyy="6.67454e-06" iyz="0.0" izz="6.67404e-06" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <mesh filename="assets/index_proximal.stl" />
      </geometry>
      <material name="metal" />
    </visual>
    <visual name="index_proximal_axle">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <cylinder radius="0.0063" length="0.0225" />
      </geometry>
      <material name="dark" />
    </visual>
    <collision>
      <origin xyz="0.025 0.0 0.0" rpy="0.0 1.5707963267948966 0.0" />
      <geometry>
        <cylinder radius="0.009" length="0.05" />
      </geometry>
    </collision>
  </link>
  <joint name="index_pip" type="revolute">
    <origin xyz="0.05 0.0 0.0" rpy="0.0 0.0 0.0" />
    <parent link="index_proximal" />
    <child link="index_medial" />
    <axis xyz="0 0 1" />
    <limit lower="-0.6283185307179586" upper="0.5410520681182421" effort="2.441" velocity="30.34" />
  </joint>
  <link name="index_medial">
    <inertial>
      <origin xyz="0.017 0.0 0.0" rpy="0.0 0.0 0.0" />
      <mass value="0.0146206" />
      <inertia ixx="6.4844e-07" ixy="0.0" ixz="0.0" iyy="2.31865e-06" iyz="0.0" izz="2.3184e-06" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <mesh filename="assets/index_medial.stl" />
      </geometry>
      <material name="metal" />
    </visual>
    <visual name="index_medial_axle">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <cylinder radius="0.005985" length="0.021375" />
      </geometry>
      <material name="dark" />
    </visual>
    <collision>
      <origin xyz="0.017 0.0 0.0" rpy="0.0 1.5707963267948966 0.0" />
      <geometry>
        <cylinder radius="0.00855" length="0.034" />
      </geometry>
    </collision>
  </link>
  <joint name="index_dip" type="revolute">
    <origin xyz="0.034 0.0 0.0" rpy="0.0 0.0 0.0" />
    <parent link="index_medial" />
    <child link="index_distal" />
    <axis xyz="0 0 1" />
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="6.071" velocity="81.52" />
  </joint>
  <link name="index_distal">
    <inertial>
      <origin xyz="0.0111775 0.0 0.0" rpy="0.0 0.0 0.0" />
      <mass value="0.00922586" />
      <inertia ixx="3.64427e-07" ixy="0.0" ixz="0.0" iyy="8.07155e-07" iyz="0.0" izz="8.07044e-07" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <mesh filename="assets/index_distal.stl" />
      </geometry>
      <material name="metal" />
    </visual>
    <visual name="index_distal_axle">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <cylinder radius="0.00567" length="0.02025" />
      </geometry>
      <material name="dark" />
    </visual>
    <collision>
      <origin xyz="0.00895 0.0 0.0" rpy="0.0 1.5707963267948966 0.0" />
      <geometry>
        <cylinder radius="0.0081" length="0.0179" />
      </geometry>
    </collision>
  </link>
  <joint name="index_tip_joint" type="fixed">
    <origin xyz="0.026 0.0 0.0" rpy="0.0 0.0 0.0" />
    <parent link="index_distal" />
    <child link="index_tip" />
  </joint>
  <link name="index_tip" />
  <joint name="middle_abd" type="revolute">
    <origin xyz="0.054 0.01 0.0" rpy="3.141592653589793 0.0 0.0" />
    <parent link="palm" />
    <child link="middle_knuckle" />
    <axis xyz="0 0 1" />
    <limit lower="-0.3490658503988659" upper="0.3490658503988659" effort="2.68" velocity="18.12" />
  </joint>
  <link name="middle_knuckle">
    <inertial>
      <origin xyz="0.004 0.0 0.0" rpy="0.0 0.0 0.0" />
      <mass value="0.00412745" />
      <inertia ixx="1.45857e-07" ixy="0.0" ixz="0.0" iyy="1.40672e-07" iyz="0.0" izz="1.40675e-07" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <mesh filename="assets/middle_knuckle.stl" />
      </geometry>
      <material name="metal" />
    </visual>
    <visual name="middle_knuckle_axle">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <cylinder radius="0.006804" length="0.02268" />
      </geometry>
      <material name="dark" />
    </visual>
  </link>
  <joint name="middle_mcp" type="revolute">
    <origin xyz="0.008 0.0 0.0" rpy="1.5707963267948966 0.0 0.0" />
    <parent link="middle_knuckle" />
    <child link="middle_proximal" />
    <axis xyz="0 0 1" />
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="10.95" velocity="81.52" />
  </joint>
  <link name="middle_proximal">
    <inertial>
      <origin xyz="0.027 0.0 0.0" rpy="0.0 0.0 0.0" />
      <mass value="0.0286698" />
      <inertia ixx="1.65243e-06" ixy="0.0" ixz="0.0" iyy="9.80706e-06" iyz="0.0" izz="9.80632e-06" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <mesh filename="assets/middle_proximal.stl" />
      </geometry>
      <material name="metal" />
    </visual>
    <visual name="middle_proximal_axle">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <cylinder radius="0.006804" length="0.0243" />
      </geometry>
      <material name="dark" />
    </visual>
    <collision>
      <origin xyz="0.027 0.0 0.0" rpy="0.0 1.5707963267948966 0.0" />
      <geometry>
        <cylinder radius="0.00972" length="0.054" />
      </geometry>
    </collision>
  </link>
  <joint name="middle_pip" type="revolute">
    <origin xyz="0.054 0.0 0.0" rpy="0.0 0.0 0.0" />
    <parent link="middle_proximal" />
    <child link="middle_medial" />
    <axis xyz="0 0 1" />
    <limit lower="-0.6283185307179586" upper="0.5410520681182421" effort="2.511" velocity="30.34" />
  </joint>
  <link name="middle_medial">
    <inertial>
      <origin xyz="0.018 0.0 0.0" rpy="0.0 0.0 0.0" />
      <mass value="0.0181134" />
      <inertia ixx="9.3668e-07" ixy="0.0" ixz="0.0" iyy="3.25644e-06" iyz="0.0" izz="3.25608e-06" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <mesh filename="assets/middle_medial.stl" />
      </geometry>
      <material name="metal" />
    </visual>
    <visual name="middle_medial_axle">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <cylinder radius="0.0064638" length="0.023085" />
      </geometry>
      <material name="dark" />
    </visual>
    <collision>
      <origin xyz="0.018 0.0 0.0" rpy="0.0 1.5707963267948966 0.0" />
      <geometry>
        <cylinder radius="0.009234" length="0.036" />
      </geometry>
    </collision>
  </link>
  <joint name="middle_dip" type="revolute">
    <origin xyz="0.036 0.0 0.0" rpy="0.0 0.0 0.0" />
    <parent link="middle_medial" />
    <child link="middle_distal" />
    <axis xyz="0 0 1" />
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="6.084" velocity="81.52" />
  </joint>
  <link name="middle_distal">
    <inertial>
      <origin xyz="0.0115317 0.0 0.0" rpy="0.0 0.0 0.0" />
      <mass value="0.0112122" />
      <inertia ixx="5.1602e-07" ixy="0.0" ixz="0.0" iyy="1.08313e-06" iyz="0.0" izz="1.08298e-06" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <mesh filename="assets/middle_distal.stl" />
      </geometry>
      <material name="metal" />
    </visual>
    <visual name="middle_distal_axle">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <cylinder radius="0.0061236" length="0.02187" />
      </geometry>
      <material name="dark" />
    </visual>
    <collision>
      <origin xyz="0.009126 0.0 0.0" rpy="0.0 1.5707963267948966 0.0" />
      <geometry>
        <cylinder radius="0.008748" length="0.018252" />
      </geometry>
    </collision>
  </link>
  <joint name="middle_tip_joint" type="fixed">
    <origin xyz="0.027 0.0 0.0" rpy="0.0 0.0 0.0" />
    <parent link="middle_distal" />
    <child link="middle_tip" />
  </joint>
  <link name="middle_tip" />
  <joint name="ring_abd" type="revolute">
    <origin xyz="0.05 -0.01 0.0" rpy="3.141592653589793 0.0 0.0" />
    <parent link="palm" />
    <child link="ring_knuckle" />
    <axis xyz="0 0 1" />
    <limit lower="-0.3490658503988659" upper="0.3490658503988659" effort="2.302" velocity="18.12" />
  </joint>
  <link name="ring_knuckle">
    <inertial>
      <origin xyz="0.004 0.0 0.0" rpy="0.0 0.0 0.0" />
      <mass value="0.0034288" />
      <inertia ixx="1.04163e-07" ixy="0.0" ixz="0.0" iyy="1.04754e-07" iyz="0.0" izz="1.04753e-07" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <mesh filename="assets/ring_knuckle.stl" />
      </geometry>
      <material name="metal" />
    </visual>
    <visual name="ring_knuckle_axle">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <cylinder radius="0.0063" length="0.02268" />
      </geometry>
      <material name="dark" />
    </visual>
  </link>
  <joint name="ring_mcp" type="revolute">
    <origin xyz="0.008 0.0 0.0" rpy="1.5707963267948966 0.0 0.0" />
    <parent link="ring_knuckle" />
    <child link="ring_proximal" />
    <axis xyz="0 0 1" />
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="9.515" velocity="81.52" />
  </joint>
  <link name="ring_proximal">
    <inertial>
      <origin xyz="0.025 0.0 0.0" rpy="0.0 0.0 0.0" />
      <mass value="0.022759" />
      <inertia ixx="1.12462e-06" ixy="0.0" ixz="0.0" iyy="6.67454e-06" iyz="0.0" izz="6.67404e-06" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <mesh filename="assets/ring_proximal.stl" />
      </geometry>
      <material name="metal" />
    </visual>
    <visual name="ring_proximal_axle">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <cylinder radius="0.0063" length="0.0225" />
      </geometry>
      <material name="dark" />
    </visual>
    <collision>
      <origin xyz="0.025 0.0 0.0" rpy="0.0 1.5707963267948966 0.0" />
      <geometry>
        <cylinder radius="0.009" length="0.05" />
      </geometry>
    </collision>
  </link>
  <joint name="ring_pip" type="revolute">
    <origin xyz="0.05 0.0 0.0" rpy="0.0 0.0 0.0" />
    <parent link="ring_proximal" />
    <child link="ring_medial" />
    <axis xyz="0 0 1" />
    <limit lower="-0.6283185307179586" upper="0.5410520681182421" effort="2.441" velocity="30.34" />
  </joint>
  <link name="ring_medial">
    <inertial>
      <origin xyz="0.017 0.0 0.0" rpy="0.0 0.0 0.0" />
      <mass value="0.0146206" />
      <inertia ixx="6.4844e-07" ixy="0.0" ixz="0.0" iyy="2.31865e-06" iyz="0.0" izz="2.3184e-06" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <mesh filename="assets/ring_medial.stl" />
      </geometry>
      <material name="metal" />
    </visual>
    <visual name="ring_medial_axle">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <cylinder radius="0.005985" length="0.021375" />
      </geometry>
      <material name="dark" />
    </visual>
    <collision>
      <origin xyz="0.017 0.0 0.0" rpy="0.0 1.5707963267948966 0.0" />
      <geometry>
        <cylinder radius="0.00855" length="0.034" />
      </geometry>
    </collision>
  </link>
  <joint name="ring_dip" type="revolute">
    <origin xyz="0.034 0.0 0.0" rpy="0.0 0.0 0.0" />
    <parent link="ring_medial" />
    <child link="ring_distal" />
    <axis xyz="0 0 1" />
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="6.071" velocity="81.52" />
  </joint>
  <link name="ring_distal">
    <inertial>
      <origin xyz="0.0111775 0.0 0.0" rpy="0.0 0.0 0.0" />
      <mass value="0.00922586" />
      <inertia ixx="3.64427e-07" ixy="0.0" ixz="0.0" iyy="8.07155e-07" iyz="0.0" izz="8.07044e-07" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <mesh filename="assets/ring_distal.stl" />
      </geometry>
      <material name="metal" />
    </visual>
    <visual name="ring_distal_axle">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <cylinder radius="0.00567" length="0.02025" />
      </geometry>
      <material name="dark" />
    </visual>
    <collision>
      <origin xyz="0.00895 0.0 0.0" rpy="0.0 1.5707963267948966 0.0" />
      <geometry>
        <cylinder radius="0.0081" length="0.0179" />
      </geometry>
    </collision>
  </link>
  <joint name="ring_tip_joint" type="fixed">
    <origin xyz="0.026 0.0 0.0" rpy="0.0 0.0 0.0" />
    <parent link="ring_distal" />
    <child link="ring_tip" />
  </joint>
  <link name="ring_tip" />
  <joint name="little_abd" type="revolute">
    <origin xyz="0.044 -0.03 0.0" rpy="3.141592653589793 0.0 0.0" />
    <parent link="palm" />
    <child link="little_knuckle" />
    <axis xyz="0 0 1" />
    <limit lower="-0.3490658503988659" upper="0.3490658503988659" effort="1.877" velocity="18.12" />
  </joint>
  <link name="little_knuckle">
    <inertial>
      <origin xyz="0.004 0.0 0.0" rpy="0.0 0.0 0.0" />
      <mass value="0.00252771" />
      <inertia ixx="5.9727e-08" ixy="0.0" ixz="0.0" iyy="6.4882e-08" iyz="0.0" izz="6.48788e-08" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <mesh filename="assets/little_knuckle.stl" />
      </geometry>
      <material name="metal" />
    </visual>
    <visual name="little_knuckle_axle">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <cylinder radius="0.005544" length="0.02268" />
      </geometry>
      <material name="dark" />
    </visual>
  </link>
  <joint name="little_mcp" type="revolute">
    <origin xyz="0.008 0.0 0.0" rpy="1.5707963267948966 0.0 0.0" />
    <parent link="little_knuckle" />
    <child link="little_proximal" />
    <axis xyz="0 0 1" />
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="7.928" velocity="81.52" />
  </joint>
  <link name="little_proximal">
    <inertial>
      <origin xyz="0.022 0.0 0.0" rpy="0.0 0.0 0.0" />
      <mass value="0.0155096" />
      <inertia ixx="5.935e-07" ixy="0.0" ixz="0.0" iyy="3.52236e-06" iyz="0.0" izz="3.5221e-06" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <mesh filename="assets/little_proximal.stl" />
      </geometry>
      <material name="metal" />
    </visual>
    <visual name="little_proximal_axle">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <cylinder radius="0.005544" length="0.0198" />
      </geometry>
      <material name="dark" />
    </visual>
    <collision>
      <origin xyz="0.022 0.0 0.0" rpy="0.0 1.5707963267948966 0.0" />
      <geometry>
        <cylinder radius="0.00792" length="0.044" />
      </geometry>
    </collision>
  </link>
  <joint name="little_pip" type="revolute">
    <origin xyz="0.044 0.0 0.0" rpy="0.0 0.0 0.0" />
    <parent link="little_proximal" />
    <child link="little_medial" />
    <axis xyz="0 0 1" />
    <limit lower="-0.6283185307179586" upper="0.5410520681182421" effort="2.355" velocity="30.34" />
  </joint>
  <link name="little_medial">
    <inertial>
      <origin xyz="0.015 0.0 0.0" rpy="0.0 0.0 0.0" />
      <mass value="0.00998596" />
      <inertia ixx="3.4299e-07" ixy="0.0" ixz="0.0" iyy="1.23112e-06" iyz="0.0" izz="1.23098e-06" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <mesh filename="assets/little_medial.stl" />
      </geometry>
      <material name="metal" />
    </visual>
    <visual name="little_medial_axle">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <cylinder radius="0.0052668" length="0.01881" />
      </geometry>
      <material name="dark" />
    </visual>
    <collision>
      <origin xyz="0.015 0.0 0.0" rpy="0.0 1.5707963267948966 0.0" />
      <geometry>
        <cylinder radius="0.007524" length="0.03" />
      </geometry>
    </collision>
  </link>
  <joint name="little_dip" type="revolute">
    <origin xyz="0.03 0.0 0.0" rpy="0.0 0.0 0.0" />
    <parent link="little_medial" />
    <child link="little_distal" />
    <axis xyz="0 0 1" />
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="6.056" velocity="81.52" />
  </joint>
  <link name="little_distal">
    <inertial>
      <origin xyz="0.0103962 0.0 0.0" rpy="0.0 0.0 0.0" />
      <mass value="0.00656925" />
      <inertia ixx="2.01206e-07" ixy="0.0" ixz="0.0" iyy="4.76502e-07" iyz="0.0" izz="4.76438e-07" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <mesh filename="assets/little_distal.stl" />
      </geometry>
      <material name="metal" />
    </visual>
    <visual name="little_distal_axle">
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <cylinder radius="0.0049896" length="0.01782" />
      </geometry>
      <material name="dark" />
    </visual>
    <collision>
      <origin xyz="0.008436 0.0 0.0" rpy="0.0 1.5707963267948966 0.0" />
      <geometry>
        <cylinder radius="0.007128" length="0.016872" />
      </geometry>
    </collision>
  </link>
  <joint name="little_tip_joint" type="fixed">
    <origin xyz="0.024 0.0 0.0" rpy="0.0 0.0 0.0" />
    <parent link="little_distal" />
    <child link="little_tip" />
  </joint>
  <link name="little_tip" />
</robot>
