<?xml version="1.0" encoding="utf-8"?>
<robot name="human_default_left">
  <!-- Generated from hand.toml by `handmap models build human_default_left`: do not edit, regenerate. -->
  <material name="skin">
    <color rgba="0.89 0.71 0.6 1.0" />
  </material>
  <link name="palm">
    <inertial>
      <origin xyz="-0.0068381 0.0027945 0.0024913" rpy="0.0 0.0 0.0" />
      <mass value="0.18428" />
      <inertia ixx="7.5051e-05" ixy="-2.129e-06" ixz="3.617e-06" iyy="0.000138131" iyz="-3.236e-06" izz="0.000189659" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <mesh filename="assets/palm.stl" />
      </geometry>
      <material name="skin" />
    </visual>
    <collision>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <mesh filename="assets/palm.stl" />
      </geometry>
    </collision>
  </link>
  <joint name="thumb_abd" type="revolute">
    <origin xyz="-0.028 0.022 0.012" rpy="-2.0943951023931957 -0.2617993877991494 0.6108652381980154" />
    <parent link="palm" />
    <child link="thumb_knuckle" />
    <axis xyz="0 0 1" />
    <limit lower="-0.5235987755982988" upper="0.5235987755982988" effort="2.646" velocity="27.17" />
  </joint>
  <link name="thumb_knuckle">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <mass value="0.000420714" />
      <inertia ixx="3.41233e-09" ixy="0.0" ixz="0.0" iyy="3.41233e-09" iyz="0.0" izz="3.41233e-09" />
    </inertial>
  </link>
  <joint name="thumb_mcp" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="1.5707963267948966 0.0 0.0" />
    <parent link="thumb_knuckle" />
    <child link="thumb_proximal" />
    <axis xyz="0 0 1" />
    <limit lower="-1.5707963267948966" upper="0.3490658503988659" effort="4.851" velocity="49.82" />
  </joint>
  <link name="thumb_proximal">
    <inertial>
      <origin xyz="0.0218749 0.0 0.0" rpy="0.0 0.0 0.0" />
      <mass value="0.014281" />
      <inertia ixx="4.8799e-07" ixy="0.0" ixz="0.0" iyy="4.34846e-06" iyz="0.0" izz="4.34614e-06" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <mesh filename="assets/thumb_proximal.stl" />
      </geometry>
      <material name="skin" />
    </visual>
    <collision>
      <origin xyz="0.0237 0.0 0.0" rpy="0.0 1.5707963267948966 0.0" />
      <geometry>
        <cylinder radius="0.0084656" length="0.0474" />
      </geometry>
    </collision>
  </link>
  <joint name="thumb_pip" type="revolute">
    <origin xyz="0.0474 0.0 0.0" rpy="0.0 0.0 0.0" />
    <parent link="thumb_proximal" />
    <child link="thumb_medial" />
    <axis xyz="0 0 1" />
    <limit lower="-1.7453292519943295" upper="0.0" effort="3.53" velocity="45.29" />
  </joint>
  <link name="thumb_medial">
    <inertial>
      <origin xyz="0.0170767 0.0 0.0" rpy="0.0 0.0 0.0" />
      <mass value="0.00890707" />
      <inertia ixx="2.3615e-07" ixy="0.0" ixz="0.0" iyy="1.76218e-06" iyz="0.0" izz="1.76111e-06" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <mesh filename="assets/thumb_medial.stl" />
      </geometry>
      <material name="skin" />
    </visual>
    <collision>
      <origin xyz="0.0185 0.0 0.0" rpy="0.0 1.5707963267948966 0.0" />
      <geometry>
        <cylinder radius="0.007475" length="0.037" />
      </geometry>
    </collision>
  </link>
  <joint name="thumb_dip" type="revolute">
    <origin xyz="0.037 0.0 0.0" rpy="0.0 0.0 0.0" />
    <parent link="thumb_medial" />
    <child link="thumb_distal" />
    <axis xyz="0 0 1" />
    <limit lower="-1.2217304763960306" upper="0.5235987755982988" effort="3.363" velocity="45.29" />
  </joint>
  <link name="thumb_distal">
    <inertial>
      <origin xyz="0.0108294 0.0 0.0" rpy="0.0 0.0 0.0" />
      <mass value="0.00489311" />
      <inertia ixx="1.01736e-07" ixy="0.0" ixz="0.0" iyy="4.8691e-07" iyz="0.0" izz="4.86524e-07" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <mesh filename="assets/thumb_distal.stl" />
      </geometry>
      <material name="skin" />
    </visual>
    <collision>
      <origin xyz="0.0116178 0.0 0.0" rpy="0.0 1.5707963267948966 0.0" />
      <geometry>
        <cylinder radius="0.0066644" length="0.0232356" />
      </geometry>
    </collision>
  </link>
  <joint name="thumb_tip_joint" type="fixed">
    <origin xyz="0.0299 0.0 0.0" rpy="0.0 0.0 0.0" />
    <parent link="thumb_distal" />
    <child link="thumb_tip" />
  </joint>
  <link name="thumb_tip" />
  <joint name="index_abd" type="revolute">
    <origin xyz="0.033 0.027 0.0" rpy="3.141592653589793 0.0 0.0" />
    <parent link="palm" />
    <child link="index_knuckle" />
    <axis xyz="0 0 1" />
    <limit lower="-0.5235987755982988" upper="0.5235987755982988" effort="2.485" velocity="27.17" />
  </joint>
  <link name="index_knuckle">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <mass value="0.000496781" />
      <inertia ixx="4.5014e-09" ixy="0.0" ixz="0.0" iyy="4.5014e-09" iyz="0.0" izz="4.5014e-09" />
    </inertial>
  </link>
  <joint name="index_mcp" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="1.5707963267948966 0.0 0.0" />
    <parent link="index_knuckle" />
    <child link="index_proximal" />
    <axis xyz="0 0 1" />
    <limit lower="-1.5707963267948966" upper="0.3490658503988659" effort="4.556" velocity="49.82" />
  </joint>
  <link name="index_proximal">
    <inertial>
      <origin xyz="0.023121 0.0 0.0" rpy="0.0 0.0 0.0" />
      <mass value="0.016863" />
      <inertia ixx="6.4373e-07" ixy="0.0" ixz="0.0" iyy="5.7363e-06" iyz="0.0" izz="5.73324e-06" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <mesh filename="assets/index_proximal.stl" />
      </geometry>
      <material name="skin" />
    </visual>
    <collision>
      <origin xyz="0.02505 0.0 0.0" rpy="0.0 1.5707963267948966 0.0" />
      <geometry>
        <cylinder radius="0.0089479" length="0.0501" />
      </geometry>
    </collision>
  </link>
  <joint name="index_pip" type="revolute">
    <origin xyz="0.0501 0.0 0.0" rpy="0.0 0.0 0.0" />
    <parent link="index_proximal" />
    <child link="index_medial" />
    <axis xyz="0 0 1" />
    <limit lower="-1.7453292519943295" upper="0.0" effort="3.419" velocity="45.29" />
  </joint>
  <link name="index_medial">
    <inertial>
      <origin xyz="0.012241 0.0 0.0" rpy="0.0 0.0 0.0" />
      <mass value="0.00795495" />
      <inertia ixx="2.3266e-07" ixy="0.0" ixz="0.0" iyy="1.06255e-06" iyz="0.0" izz="1.06175e-06" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <mesh filename="assets/index_medial.stl" />
      </geometry>
      <material name="skin" />
    </visual>
    <collision>
      <origin xyz="0.0135 0.0 0.0" rpy="0.0 1.5707963267948966 0.0" />
      <geometry>
        <cylinder radius="0.0079008" length="0.027" />
      </geometry>
    </collision>
  </link>
  <joint name="index_dip" type="revolute">
    <origin xyz="0.027 0.0 0.0" rpy="0.0 0.0 0.0" />
    <parent link="index_medial" />
    <child link="index_distal" />
    <axis xyz="0 0 1" />
    <limit lower="-1.2217304763960306" upper="0.5235987755982988" effort="3.354" velocity="45.29" />
  </joint>
  <link name="index_distal">
    <inertial>
      <origin xyz="0.0050392 0.0 0.0" rpy="0.0 0.0 0.0" />
      <mass value="0.00354023" />
      <inertia ixx="7.9535e-08" ixy="0.0" ixz="0.0" iyy="1.76694e-07" iyz="0.0" izz="1.76613e-07" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <mesh filename="assets/index_distal.stl" />
      </geometry>
      <material name="skin" />
    </visual>
    <collision>
      <origin xyz="0.00562795 0.0 0.0" rpy="0.0 1.5707963267948966 0.0" />
      <geometry>
        <cylinder radius="0.0070441" length="0.0112559" />
      </geometry>
    </collision>
  </link>
  <joint name="index_tip_joint" type="fixed">
    <origin xyz="0.0183 0.0 0.0" rpy="0.0 0.0 0.0" />
    <parent link="index_distal" />
    <child link="index_tip" />
  </joint>
  <link name="index_tip" />
  <joint name="middle_abd" type="revolute">
    <origin xyz="0.035 0.009 0.0" rpy="3.141592653589793 0.0 0.0" />
    <parent link="palm" />
    <child link="middle_knuckle" />
    <axis xyz="0 0 1" />
    <limit lower="-0.5235987755982988" upper="0.5235987755982988" effort="2.683" velocity="27.17" />
  </joint>
  <link name="middle_knuckle">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <mass value="0.000568389" />
      <inertia ixx="5.63399e-09" ixy="0.0" ixz="0.0" iyy="5.63399e-09" iyz="0.0" izz="5.63399e-09" />
    </inertial>
  </link>
  <joint name="middle_mcp" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="1.5707963267948966 0.0 0.0" />
    <parent link="middle_knuckle" />
    <child link="middle_proximal" />
    <axis xyz="0 0 1" />
    <limit lower="-1.5707963267948966" upper="0.3490658503988659" effort="4.919" velocity="49.82" />
  </joint>
  <link name="middle_proximal">
    <inertial>
      <origin xyz="0.0241824 0.0 0.0" rpy="0.0 0.0 0.0" />
      <mass value="0.0192938" />
      <inertia ixx="8.057e-07" ixy="0.0" ixz="0.0" iyy="7.17963e-06" iyz="0.0" izz="7.1758e-06" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <mesh filename="assets/middle_proximal.stl" />
      </geometry>
      <material name="skin" />
    </visual>
    <collision>
      <origin xyz="0.0262 0.0 0.0" rpy="0.0 1.5707963267948966 0.0" />
      <geometry>
        <cylinder radius="0.0093586" length="0.0524" />
      </geometry>
    </collision>
  </link>
  <joint name="middle_pip" type="revolute">
    <origin xyz="0.052399999999999995 0.0 0.0" rpy="0.0 0.0 0.0" />
    <parent link="middle_proximal" />
    <child link="middle_medial" />
    <axis xyz="0 0 1" />
    <limit lower="-1.7453292519943295" upper="0.0" effort="3.466" velocity="45.29" />
  </joint>
  <link name="middle_medial">
    <inertial>
      <origin xyz="0.0146548 0.0 0.0" rpy="0.0 0.0 0.0" />
      <mass value="0.00999546" />
      <inertia ixx="3.213e-07" ixy="0.0" ixz="0.0" iyy="1.72395e-06" iyz="0.0" izz="1.72271e-06" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <mesh filename="assets/middle_medial.stl" />
      </geometry>
      <material name="skin" />
    </visual>
    <collision>
      <origin xyz="0.01605 0.0 0.0" rpy="0.0 1.5707963267948966 0.0" />
      <geometry>
        <cylinder radius="0.0082635" length="0.0321" />
      </geometry>
    </collision>
  </link>
  <joint name="middle_dip" type="revolute">
    <origin xyz="0.032100000000000004 0.0 0.0" rpy="0.0 0.0 0.0" />
    <parent link="middle_medial" />
    <child link="middle_distal" />
    <axis xyz="0 0 1" />
    <limit lower="-1.2217304763960306" upper="0.5235987755982988" effort="3.356" velocity="45.29" />
  </joint>
  <link name="middle_distal">
    <inertial>
      <origin xyz="0.0058771 0.0 0.0" rpy="0.0 0.0 0.0" />
      <mass value="0.00428235" />
      <inertia ixx="1.05743e-07" ixy="0.0" ixz="0.0" iyy="2.54222e-07" iyz="0.0" izz="2.54071e-07" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <mesh filename="assets/middle_distal.stl" />
      </geometry>
      <material name="skin" />
    </visual>
    <collision>
      <origin xyz="0.0065163 0.0 0.0" rpy="0.0 1.5707963267948966 0.0" />
      <geometry>
        <cylinder radius="0.0073674" length="0.0130326" />
      </geometry>
    </collision>
  </link>
  <joint name="middle_tip_joint" type="fixed">
    <origin xyz="0.020399999999999998 0.0 0.0" rpy="0.0 0.0 0.0" />
    <parent link="middle_distal" />
    <child link="middle_tip" />
  </joint>
  <link name="middle_tip" />
  <joint name="ring_abd" type="revolute">
    <origin xyz="0.032 -0.009 0.0" rpy="3.141592653589793 0.0 0.0" />
    <parent link="palm" />
    <child link="ring_knuckle" />
    <axis xyz="0 0 1" />
    <limit lower="-0.5235987755982988" upper="0.5235987755982988" effort="2.519" velocity="27.17" />
  </joint>
  <link name="ring_knuckle">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <mass value="0.000464772" />
      <inertia ixx="4.02847e-09" ixy="0.0" ixz="0.0" iyy="4.02847e-09" iyz="0.0" izz="4.02847e-09" />
    </inertial>
  </link>
  <joint name="ring_mcp" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="1.5707963267948966 0.0 0.0" />
    <parent link="ring_knuckle" />
    <child link="ring_proximal" />
    <axis xyz="0 0 1" />
    <limit lower="-1.5707963267948966" upper="0.3490658503988659" effort="4.618" velocity="49.82" />
  </joint>
  <link name="ring_proximal">
    <inertial>
      <origin xyz="0.0226133 0.0 0.0" rpy="0.0 0.0 0.0" />
      <mass value="0.0157765" />
      <inertia ixx="5.761e-07" ixy="0.0" ixz="0.0" iyy="5.13363e-06" iyz="0.0" izz="5.1309e-06" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <mesh filename="assets/ring_proximal.stl" />
      </geometry>
      <material name="skin" />
    </visual>
    <collision>
      <origin xyz="0.0245 0.0 0.0" rpy="0.0 1.5707963267948966 0.0" />
      <geometry>
        <cylinder radius="0.0087514" length="0.049" />
      </geometry>
    </collision>
  </link>
  <joint name="ring_pip" type="revolute">
    <origin xyz="0.049 0.0 0.0" rpy="0.0 0.0 0.0" />
    <parent link="ring_proximal" />
    <child link="ring_medial" />
    <axis xyz="0 0 1" />
    <limit lower="-1.7453292519943295" upper="0.0" effort="3.444" velocity="45.29" />
  </joint>
  <link name="ring_medial">
    <inertial>
      <origin xyz="0.0142714 0.0 0.0" rpy="0.0 0.0 0.0" />
      <mass value="0.00841275" />
      <inertia ixx="2.3679e-07" ixy="0.0" ixz="0.0" iyy="1.33625e-06" iyz="0.0" izz="1.33532e-06" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <mesh filename="assets/ring_medial.stl" />
      </geometry>
      <material name="skin" />
    </visual>
    <collision>
      <origin xyz="0.0156 0.0 0.0" rpy="0.0 1.5707963267948966 0.0" />
      <geometry>
        <cylinder radius="0.0077273" length="0.0312" />
      </geometry>
    </collision>
  </link>
  <joint name="ring_dip" type="revolute">
    <origin xyz="0.0312 0.0 0.0" rpy="0.0 0.0 0.0" />
    <parent link="ring_medial" />
    <child link="ring_distal" />
    <axis xyz="0 0 1" />
    <limit lower="-1.2217304763960306" upper="0.5235987755982988" effort="3.355" velocity="45.29" />
  </joint>
  <link name="ring_distal">
    <inertial>
      <origin xyz="0.0060367 0.0 0.0" rpy="0.0 0.0 0.0" />
      <mass value="0.00368248" />
      <inertia ixx="7.9835e-08" ixy="0.0" ixz="0.0" iyy="2.06572e-07" iyz="0.0" izz="2.06431e-07" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <mesh filename="assets/ring_distal.stl" />
      </geometry>
      <material name="skin" />
    </visual>
    <collision>
      <origin xyz="0.0066553 0.0 0.0" rpy="0.0 1.5707963267948966 0.0" />
      <geometry>
        <cylinder radius="0.0068894" length="0.0133106" />
      </geometry>
    </collision>
  </link>
  <joint name="ring_tip_joint" type="fixed">
    <origin xyz="0.0202 0.0 0.0" rpy="0.0 0.0 0.0" />
    <parent link="ring_distal" />
    <child link="ring_tip" />
  </joint>
  <link name="ring_tip" />
  <joint name="little_abd" type="revolute">
    <origin xyz="0.025 -0.025 0.0" rpy="3.141592653589793 0.0 0.0" />
    <parent link="palm" />
    <child link="little_knuckle" />
    <axis xyz="0 0 1" />
    <limit lower="-0.5235987755982988" upper="0.5235987755982988" effort="2.163" velocity="27.17" />
  </joint>
  <link name="little_knuckle">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <mass value="0.000232542" />
      <inertia ixx="1.2703e-09" ixy="0.0" ixz="0.0" iyy="1.2703e-09" iyz="0.0" izz="1.2703e-09" />
    </inertial>
  </link>
  <joint name="little_mcp" type="revolute">
    <origin xyz="0.0 0.0 0.0" rpy="1.5707963267948966 0.0 0.0" />
    <parent link="little_knuckle" />
    <child link="little_proximal" />
    <axis xyz="0 0 1" />
    <limit lower="-1.5707963267948966" upper="0.3490658503988659" effort="3.965" velocity="49.82" />
  </joint>
  <link name="little_proximal">
    <inertial>
      <origin xyz="0.0179522 0.0 0.0" rpy="0.0 0.0 0.0" />
      <mass value="0.00789355" />
      <inertia ixx="1.8166e-07" ixy="0.0" ixz="0.0" iyy="1.6188e-06" iyz="0.0" izz="1.61794e-06" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <mesh filename="assets/little_proximal.stl" />
      </geometry>
      <material name="skin" />
    </visual>
    <collision>
      <origin xyz="0.01945 0.0 0.0" rpy="0.0 1.5707963267948966 0.0" />
      <geometry>
        <cylinder radius="0.0069475" length="0.0389" />
      </geometry>
    </collision>
  </link>
  <joint name="little_pip" type="revolute">
    <origin xyz="0.0389 0.0 0.0" rpy="0.0 0.0 0.0" />
    <parent link="little_proximal" />
    <child link="little_medial" />
    <axis xyz="0 0 1" />
    <limit lower="-1.7453292519943295" upper="0.0" effort="3.377" velocity="45.29" />
  </joint>
  <link name="little_medial">
    <inertial>
      <origin xyz="0.0100494 0.0 0.0" rpy="0.0 0.0 0.0" />
      <mass value="0.00386863" />
      <inertia ixx="6.8348e-08" ixy="0.0" ixz="0.0" iyy="3.33171e-07" iyz="0.0" izz="3.32925e-07" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <mesh filename="assets/little_medial.stl" />
      </geometry>
      <material name="skin" />
    </visual>
    <collision>
      <origin xyz="0.01105 0.0 0.0" rpy="0.0 1.5707963267948966 0.0" />
      <geometry>
        <cylinder radius="0.0061345" length="0.0221" />
      </geometry>
    </collision>
  </link>
  <joint name="little_dip" type="revolute">
    <origin xyz="0.0221 0.0 0.0" rpy="0.0 0.0 0.0" />
    <parent link="little_medial" />
    <child link="little_distal" />
    <axis xyz="0 0 1" />
    <limit lower="-1.2217304763960306" upper="0.5235987755982988" effort="3.353" velocity="45.29" />
  </joint>
  <link name="little_distal">
    <inertial>
      <origin xyz="0.0055454 0.0 0.0" rpy="0.0 0.0 0.0" />
      <mass value="0.00200103" />
      <inertia ixx="2.75101e-08" ixy="0.0" ixz="0.0" iyy="8.06202e-08" iyz="0.0" izz="8.05576e-08" />
    </inertial>
    <visual>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
      <geometry>
        <mesh filename="assets/little_distal.stl" />
      </geometry>
      <material name="skin" />
    </visual>
    <collision>
      <origin xyz="0.00606535 0.0 0.0" rpy="0.0 1.5707963267948966 0.0" />
      <geometry>
        <cylinder radius="0.0054693" length="0.0121307" />
      </geometry>
    </collision>
  </link>
  <joint name="little_tip_joint" type="fixed">
    <origin xyz="0.0176 0.0 0.0" rpy="0.0 0.0 0.0" />
    <parent link="little_distal" />
    <child link="little_tip" />
  </joint>
  <link name="little_tip" />
</robot>
