<?xml version='1.0' encoding='ASCII'?>
<robot name="baxter">
  <link name="base"/>
  <link name="torso">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="35.336455"/>
      <inertia ixx="1.849155" ixy="-0.000354" ixz="-0.154188" iyy="1.662671" iyz="0.003292" izz="0.802239"/>
    </inertial>
    <visual>
      <geometry>
        <mesh filename="package://example-robot-data/robots/baxter_description/meshes/torso/base_link.DAE"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="darkgray">
        <color rgba="0.2 0.2 0.2 1.0"/>
      </material>
    </visual>
    <collision>
      <geometry>
        <mesh filename="package://example-robot-data/robots/baxter_description/meshes/torso/base_link_collision.DAE"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    </collision>
  </link>
  <link name="left_torso_itb">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="0.0001"/>
      <inertia ixx="1e-08" ixy="0.0" ixz="0.0" iyy="1e-08" iyz="0.0" izz="1e-08"/>
    </inertial>
  </link>
  <link name="right_torso_itb">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="0.0001"/>
      <inertia ixx="1e-08" ixy="0.0" ixz="0.0" iyy="1e-08" iyz="0.0" izz="1e-08"/>
    </inertial>
  </link>
  <link name="head">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="0.547767"/>
      <inertia ixx="0.004641" ixy="0.000159" ixz="0.000242" iyy="0.003295" iyz="-0.001324" izz="0.003415"/>
    </inertial>
    <visual>
      <geometry>
        <mesh filename="package://example-robot-data/robots/baxter_description/meshes/head/H0.DAE"/>
      </geometry>
      <origin xyz="0.0 0.0 0.00953" rpy="0.0 -0.0 0.0"/>
      <material name="darkgray">
        <color rgba="0.2 0.2 0.2 1.0"/>
      </material>
    </visual>
    <collision>
      <geometry>
        <sphere radius="0.001"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    </collision>
  </link>
  <link name="sonar_ring">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="0.0001"/>
      <inertia ixx="1e-08" ixy="0.0" ixz="0.0" iyy="1e-08" iyz="0.0" izz="1e-08"/>
    </inertial>
    <visual>
      <geometry>
        <cylinder radius="0.085" length="0.01"/>
      </geometry>
      <origin xyz="-0.0347 0.0 0.00953" rpy="0.0 -0.0 0.0"/>
      <material name="darkgray">
        <color rgba="0.2 0.2 0.2 1.0"/>
      </material>
    </visual>
    <collision>
      <geometry>
        <sphere radius="0.001"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    </collision>
  </link>
  <link name="screen">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="0.440171"/>
      <inertia ixx="0.004006" ixy="0.00023" ixz="2e-06" iyy="0.0028" iyz="2.9e-05" izz="0.001509"/>
    </inertial>
    <visual>
      <geometry>
        <mesh filename="package://example-robot-data/robots/baxter_description/meshes/head/H1.DAE"/>
      </geometry>
      <origin xyz="0.0 -0.00953 -0.0347" rpy="0.0 -1.57079632679 0.0"/>
      <material name="darkred">
        <color rgba="0.5 0.1 0.1 1.0"/>
      </material>
    </visual>
    <collision>
      <geometry>
        <sphere radius="0.001"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    </collision>
  </link>
  <link name="display">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="0.0001"/>
      <inertia ixx="1e-08" ixy="0.0" ixz="0.0" iyy="1e-08" iyz="0.0" izz="1e-08"/>
    </inertial>
    <visual>
      <geometry>
        <box size="0.218 0.16 0.001"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.2617993877991494 -0.0 0.0"/>
      <material name="black">
        <color rgba="0.0 0.0 0.0 1.0"/>
      </material>
    </visual>
  </link>
  <link name="head_camera_link">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="0.0001"/>
      <inertia ixx="1e-08" ixy="0.0" ixz="0.0" iyy="1e-08" iyz="0.0" izz="1e-08"/>
    </inertial>
  </link>
  <link name="dummyhead1">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="0.0001"/>
      <inertia ixx="1e-08" ixy="0.0" ixz="0.0" iyy="1e-08" iyz="0.0" izz="1e-08"/>
    </inertial>
  </link>
  <link name="collision_head_link_1">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="0.0001"/>
      <inertia ixx="1e-08" ixy="0.0" ixz="0.0" iyy="1e-08" iyz="0.0" izz="1e-08"/>
    </inertial>
    <visual>
      <geometry>
        <sphere radius="0.001"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="red">
        <color rgba="0.8 0.3 0.3 0.3"/>
      </material>
    </visual>
    <collision>
      <geometry>
        <sphere radius="0.22"/>
      </geometry>
      <origin xyz="-0.07 -0.04 0.0" rpy="0.0 -0.0 0.0"/>
    </collision>
  </link>
  <link name="collision_head_link_2">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="0.0001"/>
      <inertia ixx="1e-08" ixy="0.0" ixz="0.0" iyy="1e-08" iyz="0.0" izz="1e-08"/>
    </inertial>
    <visual>
      <geometry>
        <sphere radius="0.001"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="red">
        <color rgba="0.8 0.3 0.3 0.3"/>
      </material>
    </visual>
    <collision>
      <geometry>
        <sphere radius="0.22"/>
      </geometry>
      <origin xyz="-0.07 0.04 0.0" rpy="0.0 -0.0 0.0"/>
    </collision>
  </link>
  <link name="right_arm_mount">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="0.0001"/>
      <inertia ixx="1e-08" ixy="0.0" ixz="0.0" iyy="1e-08" iyz="0.0" izz="1e-08"/>
    </inertial>
  </link>
  <link name="right_upper_shoulder">
    <inertial>
      <origin xyz="0.01783 0.00086 0.19127" rpy="0.0 -0.0 0.0"/>
      <mass value="5.70044"/>
      <inertia ixx="0.04709102262" ixy="0.00012787556" ixz="0.00614870039" iyy="0.03766976455" iyz="0.00078086899" izz="0.03595988478"/>
    </inertial>
    <visual>
      <geometry>
        <mesh filename="package://example-robot-data/robots/baxter_description/meshes/upper_shoulder/S0.DAE"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="darkred">
        <color rgba="0.5 0.1 0.1 1.0"/>
      </material>
    </visual>
    <collision>
      <geometry>
        <cylinder radius="0.06" length="0.2722"/>
      </geometry>
      <origin xyz="0.0 0.0 0.1361" rpy="0.0 -0.0 0.0"/>
    </collision>
  </link>
  <link name="right_lower_shoulder">
    <inertial>
      <origin xyz="0.06845 0.00269 -0.00529" rpy="0.0 -0.0 0.0"/>
      <mass value="3.22698"/>
      <inertia ixx="0.01175209419" ixy="-0.00030096398" ixz="0.00207675762" iyy="0.0278859752" iyz="-0.00018821993" izz="0.02078749298"/>
    </inertial>
    <visual>
      <geometry>
        <mesh filename="package://example-robot-data/robots/baxter_description/meshes/lower_shoulder/S1.DAE"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="darkred">
        <color rgba="0.5 0.1 0.1 1.0"/>
      </material>
    </visual>
    <collision>
      <geometry>
        <cylinder radius="0.06" length="0.12"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    </collision>
  </link>
  <link name="right_upper_elbow">
    <inertial>
      <origin xyz="-0.00276 0.00132 0.18086" rpy="0.0 -0.0 0.0"/>
      <mass value="4.31272"/>
      <inertia ixx="0.02661733557" ixy="0.00029270634" ixz="0.00392189887" iyy="0.02844355207" iyz="0.0010838933" izz="0.01248008322"/>
    </inertial>
    <visual>
      <geometry>
        <mesh filename="package://example-robot-data/robots/baxter_description/meshes/upper_elbow/E0.DAE"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="darkred">
        <color rgba="0.5 0.1 0.1 1.0"/>
      </material>
    </visual>
    <collision>
      <geometry>
        <cylinder radius="0.06" length="0.107"/>
      </geometry>
      <origin xyz="0.0 0.0 -0.0535" rpy="0.0 -0.0 0.0"/>
    </collision>
  </link>
  <link name="right_upper_elbow_visual">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="0.0001"/>
      <inertia ixx="1e-08" ixy="0.0" ixz="0.0" iyy="1e-08" iyz="0.0" izz="1e-08"/>
    </inertial>
    <collision>
      <geometry>
        <cylinder radius="0.06" length="0.273"/>
      </geometry>
      <origin xyz="0.0 0.0 0.1365" rpy="0.0 -0.0 0.0"/>
    </collision>
  </link>
  <link name="right_lower_elbow">
    <inertial>
      <origin xyz="0.02611 0.00159 -0.01117" rpy="0.0 -0.0 0.0"/>
      <mass value="2.07206"/>
      <inertia ixx="0.00711582686" ixy="0.00036036173" ixz="0.0007459496" iyy="0.01318227876" iyz="-0.00019663418" izz="0.00926852064"/>
    </inertial>
    <visual>
      <geometry>
        <mesh filename="package://example-robot-data/robots/baxter_description/meshes/lower_elbow/E1.DAE"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="darkred">
        <color rgba="0.5 0.1 0.1 1.0"/>
      </material>
    </visual>
    <collision>
      <geometry>
        <cylinder radius="0.06" length="0.1"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    </collision>
  </link>
  <link name="right_upper_forearm">
    <inertial>
      <origin xyz="-0.00168 0.0046 0.13952" rpy="0.0 -0.0 0.0"/>
      <mass value="2.24665"/>
      <inertia ixx="0.01667742825" ixy="0.00018403705" ixz="0.00018657629" iyy="0.01675457264" iyz="-0.00064732352" izz="0.0037463115"/>
    </inertial>
    <visual>
      <geometry>
        <mesh filename="package://example-robot-data/robots/baxter_description/meshes/upper_forearm/W0.DAE"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="darkred">
        <color rgba="0.5 0.1 0.1 1.0"/>
      </material>
    </visual>
    <collision>
      <geometry>
        <cylinder radius="0.06" length="0.088"/>
      </geometry>
      <origin xyz="0.0 0.0 -0.044" rpy="0.0 -0.0 0.0"/>
    </collision>
  </link>
  <link name="right_upper_forearm_visual">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="0.0001"/>
      <inertia ixx="1e-08" ixy="0.0" ixz="0.0" iyy="1e-08" iyz="0.0" izz="1e-08"/>
    </inertial>
    <collision>
      <geometry>
        <cylinder radius="0.06" length="0.272"/>
      </geometry>
      <origin xyz="0.0 0.0 0.136" rpy="0.0 -0.0 0.0"/>
    </collision>
  </link>
  <link name="right_arm_itb">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="0.0001"/>
      <inertia ixx="1e-08" ixy="0.0" ixz="0.0" iyy="1e-08" iyz="0.0" izz="1e-08"/>
    </inertial>
  </link>
  <link name="right_lower_forearm">
    <inertial>
      <origin xyz="0.06041 0.00697 0.006" rpy="0.0 -0.0 0.0"/>
      <mass value="1.60979"/>
      <inertia ixx="0.00387607152" ixy="-0.00044384784" ixz="-0.00021115038" iyy="0.00700537914" iyz="0.00015348067" izz="0.0055275524"/>
    </inertial>
    <visual>
      <geometry>
        <mesh filename="package://example-robot-data/robots/baxter_description/meshes/lower_forearm/W1.DAE"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="darkred">
        <color rgba="0.5 0.1 0.1 1.0"/>
      </material>
    </visual>
    <collision>
      <geometry>
        <cylinder radius="0.06" length="0.1"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    </collision>
  </link>
  <link name="right_wrist">
    <inertial>
      <origin xyz="0.00198 0.00125 0.01855" rpy="0.0 -0.0 0.0"/>
      <mass value="0.35093"/>
      <inertia ixx="0.00025289155" ixy="5.75311e-06" ixz="-1.59345e-06" iyy="0.0002688601" iyz="-5.19818e-06" izz="0.0003074118"/>
    </inertial>
    <visual>
      <geometry>
        <mesh filename="package://example-robot-data/robots/baxter_description/meshes/wrist/W2.DAE"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="lightgrey">
        <color rgba="0.1 0.1 0.1 1.0"/>
      </material>
    </visual>
    <collision>
      <geometry>
        <cylinder radius="0.06" length="0.165"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    </collision>
  </link>
  <link name="right_hand_link">
    <inertial>
      <origin xyz="0.01093 0.00042 -0.01532" rpy="0.0 -0.0 0.0"/>
      <mass value="0.19125"/>
      <inertia ixx="0.00017588" ixy="1.47073e-06" ixz="2.43633e-05" iyy="0.00021166377" iyz="1.72689e-06" izz="0.00023745397"/>
    </inertial>
    <collision>
      <geometry>
        <cylinder radius="0.04" length="0.0464"/>
      </geometry>
      <origin xyz="0.0 0.0 -0.0232" rpy="0.0 -0.0 0.0"/>
    </collision>
  </link>
  <link name="right_hand_camera_link">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="0.0001"/>
      <inertia ixx="1e-08" ixy="0.0" ixz="0.0" iyy="1e-08" iyz="0.0" izz="1e-08"/>
    </inertial>
    <visual>
      <geometry>
        <cylinder radius="0.02" length="0.01"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="blue">
        <color rgba="0.0 0.0 1.0 0.8"/>
      </material>
    </visual>
  </link>
  <link name="right_hand_camera_axis_link">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="0.0001"/>
      <inertia ixx="1e-08" ixy="0.0" ixz="0.0" iyy="1e-08" iyz="0.0" izz="1e-08"/>
    </inertial>
  </link>
  <link name="right_hand_range_link">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="0.0001"/>
      <inertia ixx="1e-08" ixy="0.0" ixz="0.0" iyy="1e-08" iyz="0.0" izz="1e-08"/>
    </inertial>
    <visual>
      <geometry>
        <box size="0.005 0.02 0.005"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="blue">
        <color rgba="0.0 0.0 1.0 0.8"/>
      </material>
    </visual>
  </link>
  <link name="right_hand_accelerometer_link">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="0.0001"/>
      <inertia ixx="1e-08" ixy="0.0" ixz="0.0" iyy="1e-08" iyz="0.0" izz="1e-08"/>
    </inertial>
    <visual>
      <geometry>
        <box size="0.01 0.01 0.01"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="black">
        <color rgba="0.0 0.0 0.0 1.0"/>
      </material>
    </visual>
  </link>
  <link name="left_arm_mount">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="0.0001"/>
      <inertia ixx="1e-08" ixy="0.0" ixz="0.0" iyy="1e-08" iyz="0.0" izz="1e-08"/>
    </inertial>
  </link>
  <link name="left_upper_shoulder">
    <inertial>
      <origin xyz="0.013671245362453623 -0.0017776365286338255 0.18241158488013798" rpy="0.0 -0.0 0.0"/>
      <mass value="5.9366038801951335"/>
      <inertia ixx="0.05322337004036043" ixy="0.0007407792530787226" ixz="0.005797459468327941" iyy="0.03337550302095492" iyz="-0.0006167917437292868" izz="0.04064836254510604"/>
    </inertial>
    <visual>
      <geometry>
        <mesh filename="package://example-robot-data/robots/baxter_description/meshes/upper_shoulder/S0.DAE"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="darkred">
        <color rgba="0.5 0.1 0.1 1.0"/>
      </material>
    </visual>
    <collision>
      <geometry>
        <cylinder radius="0.06" length="0.2722"/>
      </geometry>
      <origin xyz="0.0 0.0 0.1361" rpy="0.0 -0.0 0.0"/>
    </collision>
  </link>
  <link name="left_lower_shoulder">
    <inertial>
      <origin xyz="0.07252851270850685 -0.0035468249767305897 -0.018627577541800156" rpy="0.0 -0.0 0.0"/>
      <mass value="3.4814389008494744"/>
      <inertia ixx="0.009827617568422636" ixy="0.00011268760362073974" ixz="0.0014043490995671241" iyy="0.025357966561991605" iyz="-0.00035570842195530245" izz="0.017471822430456745"/>
    </inertial>
    <visual>
      <geometry>
        <mesh filename="package://example-robot-data/robots/baxter_description/meshes/lower_shoulder/S1.DAE"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="darkred">
        <color rgba="0.5 0.1 0.1 1.0"/>
      </material>
    </visual>
    <collision>
      <geometry>
        <cylinder radius="0.06" length="0.12"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    </collision>
  </link>
  <link name="left_upper_elbow">
    <inertial>
      <origin xyz="0.014397256239117777 0.00029891457253567485 0.1834133014075493" rpy="0.0 -0.0 0.0"/>
      <mass value="3.9779497324140727"/>
      <inertia ixx="0.024341974776649632" ixy="0.0014902256659284831" ixz="0.0030509872202609564" iyy="0.02796968825209764" iyz="0.0017511746701208658" izz="0.012514010288833172"/>
    </inertial>
    <visual>
      <geometry>
        <mesh filename="package://example-robot-data/robots/baxter_description/meshes/upper_elbow/E0.DAE"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="darkred">
        <color rgba="0.5 0.1 0.1 1.0"/>
      </material>
    </visual>
    <collision>
      <geometry>
        <cylinder radius="0.06" length="0.107"/>
      </geometry>
      <origin xyz="0.0 0.0 -0.0535" rpy="0.0 -0.0 0.0"/>
    </collision>
  </link>
  <link name="left_upper_elbow_visual">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="0.0001"/>
      <inertia ixx="1e-08" ixy="0.0" ixz="0.0" iyy="1e-08" iyz="0.0" izz="1e-08"/>
    </inertial>
    <collision>
      <geometry>
        <cylinder radius="0.06" length="0.273"/>
      </geometry>
      <origin xyz="0.0 0.0 0.1365" rpy="0.0 -0.0 0.0"/>
    </collision>
  </link>
  <link name="left_lower_elbow">
    <inertial>
      <origin xyz="0.029051065400963534 -0.006097894310326133 -0.01935805445954579" rpy="0.0 -0.0 0.0"/>
      <mass value="2.0432248359512553"/>
      <inertia ixx="0.008261052353860777" ixy="0.0004598571913346977" ixz="0.0008003310557273518" iyy="0.015748861450219" iyz="-0.0001472346240126831" izz="0.010176000678295079"/>
    </inertial>
    <visual>
      <geometry>
        <mesh filename="package://example-robot-data/robots/baxter_description/meshes/lower_elbow/E1.DAE"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="darkred">
        <color rgba="0.5 0.1 0.1 1.0"/>
      </material>
    </visual>
    <collision>
      <geometry>
        <cylinder radius="0.06" length="0.1"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    </collision>
  </link>
  <link name="left_upper_forearm">
    <inertial>
      <origin xyz="-0.008806553322434893 0.010159281563656987 0.1551011167872607" rpy="0.0 -0.0 0.0"/>
      <mass value="2.400070144093366"/>
      <inertia ixx="0.016535972411414433" ixy="-0.0014822135882494216" ixz="0.00040697205089567723" iyy="0.01559486598929969" iyz="-0.0004587959351808692" izz="0.0035212342208732266"/>
    </inertial>
    <visual>
      <geometry>
        <mesh filename="package://example-robot-data/robots/baxter_description/meshes/upper_forearm/W0.DAE"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="darkred">
        <color rgba="0.5 0.1 0.1 1.0"/>
      </material>
    </visual>
    <collision>
      <geometry>
        <cylinder radius="0.06" length="0.088"/>
      </geometry>
      <origin xyz="0.0 0.0 -0.044" rpy="0.0 -0.0 0.0"/>
    </collision>
  </link>
  <link name="left_upper_forearm_visual">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="0.0001"/>
      <inertia ixx="1e-08" ixy="0.0" ixz="0.0" iyy="1e-08" iyz="0.0" izz="1e-08"/>
    </inertial>
    <collision>
      <geometry>
        <cylinder radius="0.06" length="0.272"/>
      </geometry>
      <origin xyz="0.0 0.0 0.136" rpy="0.0 -0.0 0.0"/>
    </collision>
  </link>
  <link name="left_arm_itb">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="0.0001"/>
      <inertia ixx="1e-08" ixy="0.0" ixz="0.0" iyy="1e-08" iyz="0.0" izz="1e-08"/>
    </inertial>
  </link>
  <link name="left_lower_forearm">
    <inertial>
      <origin xyz="0.05522223413235265 0.0006767378470770189 0.013228238456771662" rpy="0.0 -0.0 0.0"/>
      <mass value="1.5982166975794803"/>
      <inertia ixx="0.00347328752470465" ixy="-0.0004950415593896659" ixz="-0.00019309101774767567" iyy="0.006966635859452451" iyz="3.955075161605406e-05" izz="0.0053313124240196635"/>
    </inertial>
    <visual>
      <geometry>
        <mesh filename="package://example-robot-data/robots/baxter_description/meshes/lower_forearm/W1.DAE"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="darkred">
        <color rgba="0.5 0.1 0.1 1.0"/>
      </material>
    </visual>
    <collision>
      <geometry>
        <cylinder radius="0.06" length="0.1"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    </collision>
  </link>
  <link name="left_wrist">
    <inertial>
      <origin xyz="0.013811771548278295 0.015158606167951363 0.013177928398414685" rpy="0.0 -0.0 0.0"/>
      <mass value="0.3422716297231084"/>
      <inertia ixx="0.0002677413256625381" ixy="-1.4835027118273386e-05" ixz="-2.406751858573744e-06" iyy="0.0002265857646627437" iyz="-7.482311871961721e-06" izz="0.00027508601794995534"/>
    </inertial>
    <visual>
      <geometry>
        <mesh filename="package://example-robot-data/robots/baxter_description/meshes/wrist/W2.DAE"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="lightgrey">
        <color rgba="0.1 0.1 0.1 1.0"/>
      </material>
    </visual>
    <collision>
      <geometry>
        <cylinder radius="0.06" length="0.165"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    </collision>
  </link>
  <link name="left_hand_link">
    <inertial>
      <origin xyz="0.0022685113950264603 0.010925710984760592 -0.028465481023079667" rpy="0.0 -0.0 0.0"/>
      <mass value="0.19962690951330178"/>
      <inertia ixx="0.00018717451024083558" ixy="1.6449124754429408e-06" ixz="2.108141778312301e-05" iyy="0.00024060222626731952" iyz="9.586509663390552e-08" izz="0.00024347959847912927"/>
    </inertial>
    <collision>
      <geometry>
        <cylinder radius="0.04" length="0.0464"/>
      </geometry>
      <origin xyz="0.0 0.0 -0.0232" rpy="0.0 -0.0 0.0"/>
    </collision>
  </link>
  <link name="left_hand_camera_link">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="0.0001"/>
      <inertia ixx="1e-08" ixy="0.0" ixz="0.0" iyy="1e-08" iyz="0.0" izz="1e-08"/>
    </inertial>
    <visual>
      <geometry>
        <cylinder radius="0.02" length="0.01"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="blue">
        <color rgba="0.0 0.0 1.0 0.8"/>
      </material>
    </visual>
  </link>
  <link name="left_hand_camera_axis_link">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="0.0001"/>
      <inertia ixx="1e-08" ixy="0.0" ixz="0.0" iyy="1e-08" iyz="0.0" izz="1e-08"/>
    </inertial>
  </link>
  <link name="left_hand_range_link">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="0.0001"/>
      <inertia ixx="1e-08" ixy="0.0" ixz="0.0" iyy="1e-08" iyz="0.0" izz="1e-08"/>
    </inertial>
    <visual>
      <geometry>
        <box size="0.005 0.02 0.005"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="blue">
        <color rgba="0.0 0.0 1.0 0.8"/>
      </material>
    </visual>
  </link>
  <link name="left_hand_accelerometer_link">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="0.0001"/>
      <inertia ixx="1e-08" ixy="0.0" ixz="0.0" iyy="1e-08" iyz="0.0" izz="1e-08"/>
    </inertial>
    <visual>
      <geometry>
        <box size="0.01 0.01 0.01"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="black">
        <color rgba="0.0 0.0 0.0 1.0"/>
      </material>
    </visual>
  </link>
  <link name="pedestal">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="60.86397744"/>
      <inertia ixx="5.0635929" ixy="0.00103417" ixz="0.80199628" iyy="6.08689388" iyz="0.00105311" izz="4.96191932"/>
    </inertial>
    <visual>
      <geometry>
        <mesh filename="package://example-robot-data/robots/baxter_description/meshes/base/PEDESTAL.DAE"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <material name="darkgray">
        <color rgba="0.2 0.2 0.2 1.0"/>
      </material>
    </visual>
    <collision>
      <geometry>
        <mesh filename="package://example-robot-data/robots/baxter_description/meshes/base/pedestal_link_collision.DAE"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    </collision>
  </link>
  <link name="left_gripper_base_link">
    <inertial>
      <origin xyz="-0.01584910193425576 0.00495768581853087 0.004624862920533892" rpy="1.5707963267997933 -2.0682310711021444e-13 3.141592653589793"/>
      <mass value="0.2734649034130113"/>
      <inertia ixx="2.307532216817234e-08" ixy="7.071607077139047e-11" ixz="-1.1110170329722127e-11" iyy="3.1270474617892774e-08" iyz="-3.3439560978355303e-10" izz="2.2358872568167007e-08"/>
    </inertial>
    <visual>
      <geometry>
        <mesh filename="package://example-robot-data/robots/baxter_description/meshes/electric_gripper/electric_gripper_base.DAE"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="1.5707963267997933 -2.0682310711021444e-13 3.141592653589793"/>
    </visual>
    <collision>
      <geometry>
        <cylinder radius="0.029" length="0.1"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="1.5707963267997933 -2.0682310711021444e-13 3.141592653589793"/>
    </collision>
  </link>
  <link name="l_gripper_l_finger">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 3.1415926535895866"/>
      <mass value="0.02"/>
      <inertia ixx="0.01" ixy="0.0" ixz="0.0" iyy="0.01" iyz="0.0" izz="0.01"/>
    </inertial>
    <visual>
      <geometry>
        <mesh filename="package://example-robot-data/robots/baxter_description/meshes/electric_gripper/fingers/extended_narrow.DAE"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 3.1415926535895866"/>
    </visual>
    <collision>
      <geometry>
        <box size="0.01 0.0135 0.1127"/>
      </geometry>
      <origin xyz="0.0 0.01725 0.0615" rpy="0.0 -0.0 3.1415926535895866"/>
    </collision>
    <collision>
      <geometry>
        <box size="0.01 0.05 0.017"/>
      </geometry>
      <origin xyz="-0.005 -0.003 0.0083" rpy="0.0 -0.0 3.1415926535895866"/>
    </collision>
  </link>
  <link name="l_gripper_l_finger_tip">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 -3.1415926535895866"/>
      <mass value="0.01"/>
      <inertia ixx="0.01" ixy="0.0" ixz="0.0" iyy="0.01" iyz="0.0" izz="0.01"/>
    </inertial>
    <visual>
      <geometry>
        <mesh filename="package://example-robot-data/robots/baxter_description/meshes/electric_gripper/fingers/paddle_tip.DAE"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 -3.1415926535895866"/>
    </visual>
    <collision>
      <geometry>
        <box size="0.042 0.0065 0.037"/>
      </geometry>
      <origin xyz="0.0 -0.0045 -0.015" rpy="0.0 -0.0 -3.1415926535895866"/>
    </collision>
  </link>
  <link name="l_gripper_r_finger">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="0.02"/>
      <inertia ixx="0.01" ixy="0.0" ixz="0.0" iyy="0.01" iyz="0.0" izz="0.01"/>
    </inertial>
    <visual>
      <geometry>
        <mesh filename="package://example-robot-data/robots/baxter_description/meshes/electric_gripper/fingers/extended_narrow.DAE"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    </visual>
    <collision>
      <geometry>
        <box size="0.01 0.0135 0.1127"/>
      </geometry>
      <origin xyz="0.0 -0.01725 0.0615" rpy="0.0 -0.0 0.0"/>
    </collision>
    <collision>
      <geometry>
        <box size="0.01 0.05 0.017"/>
      </geometry>
      <origin xyz="0.005 0.003 0.0083" rpy="0.0 -0.0 0.0"/>
    </collision>
  </link>
  <link name="l_gripper_r_finger_tip">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="0.01"/>
      <inertia ixx="0.01" ixy="0.0" ixz="0.0" iyy="0.01" iyz="0.0" izz="0.01"/>
    </inertial>
    <visual>
      <geometry>
        <mesh filename="package://example-robot-data/robots/baxter_description/meshes/electric_gripper/fingers/paddle_tip.DAE"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    </visual>
    <collision>
      <geometry>
        <box size="0.042 0.0065 0.037"/>
      </geometry>
      <origin xyz="0.0 0.0045 -0.015" rpy="0.0 -0.0 0.0"/>
    </collision>
  </link>
  <link name="left_gripper">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="0.0001"/>
      <inertia ixx="0.0" ixy="0.0" ixz="0.0" iyy="0.0" iyz="0.0" izz="0.0"/>
    </inertial>
  </link>
  <link name="right_gripper_base_link">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="1.5707963267997933 -2.0682310711021444e-13 3.141592653589793"/>
      <mass value="0.3"/>
      <inertia ixx="2e-08" ixy="0.0" ixz="0.0" iyy="3e-08" iyz="0.0" izz="2e-08"/>
    </inertial>
    <visual>
      <geometry>
        <mesh filename="package://example-robot-data/robots/baxter_description/meshes/electric_gripper/electric_gripper_base.DAE"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="1.5707963267997933 -2.0682310711021444e-13 3.141592653589793"/>
    </visual>
    <collision>
      <geometry>
        <cylinder radius="0.029" length="0.1"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="1.5707963267997933 -2.0682310711021444e-13 3.141592653589793"/>
    </collision>
  </link>
  <link name="r_gripper_l_finger">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 3.1415926535895866"/>
      <mass value="0.02"/>
      <inertia ixx="0.01" ixy="0.0" ixz="0.0" iyy="0.01" iyz="0.0" izz="0.01"/>
    </inertial>
    <visual>
      <geometry>
        <mesh filename="package://example-robot-data/robots/baxter_description/meshes/electric_gripper/fingers/extended_narrow.DAE"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 3.1415926535895866"/>
    </visual>
    <collision>
      <geometry>
        <box size="0.01 0.0135 0.1127"/>
      </geometry>
      <origin xyz="0.0 0.01725 0.0615" rpy="0.0 -0.0 3.1415926535895866"/>
    </collision>
    <collision>
      <geometry>
        <box size="0.01 0.05 0.017"/>
      </geometry>
      <origin xyz="-0.005 -0.003 0.0083" rpy="0.0 -0.0 3.1415926535895866"/>
    </collision>
  </link>
  <link name="r_gripper_l_finger_tip">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 -3.1415926535895866"/>
      <mass value="0.01"/>
      <inertia ixx="0.01" ixy="0.0" ixz="0.0" iyy="0.01" iyz="0.0" izz="0.01"/>
    </inertial>
    <visual>
      <geometry>
        <mesh filename="package://example-robot-data/robots/baxter_description/meshes/electric_gripper/fingers/half_round_tip.DAE"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 -3.1415926535895866"/>
    </visual>
    <collision>
      <geometry>
        <cylinder radius="0.008" length="0.037"/>
      </geometry>
      <origin xyz="0.0 -0.0045 -0.015" rpy="0.0 -0.0 -3.1415926535895866"/>
    </collision>
  </link>
  <link name="r_gripper_r_finger">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="0.02"/>
      <inertia ixx="0.01" ixy="0.0" ixz="0.0" iyy="0.01" iyz="0.0" izz="0.01"/>
    </inertial>
    <visual>
      <geometry>
        <mesh filename="package://example-robot-data/robots/baxter_description/meshes/electric_gripper/fingers/extended_narrow.DAE"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    </visual>
    <collision>
      <geometry>
        <box size="0.01 0.0135 0.1127"/>
      </geometry>
      <origin xyz="0.0 -0.01725 0.0615" rpy="0.0 -0.0 0.0"/>
    </collision>
    <collision>
      <geometry>
        <box size="0.01 0.05 0.017"/>
      </geometry>
      <origin xyz="0.005 0.003 0.0083" rpy="0.0 -0.0 0.0"/>
    </collision>
  </link>
  <link name="r_gripper_r_finger_tip">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="0.01"/>
      <inertia ixx="0.01" ixy="0.0" ixz="0.0" iyy="0.01" iyz="0.0" izz="0.01"/>
    </inertial>
    <visual>
      <geometry>
        <mesh filename="package://example-robot-data/robots/baxter_description/meshes/electric_gripper/fingers/half_round_tip.DAE"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    </visual>
    <collision>
      <geometry>
        <cylinder radius="0.008" length="0.037"/>
      </geometry>
      <origin xyz="0.0 0.0045 -0.015" rpy="0.0 -0.0 0.0"/>
    </collision>
  </link>
  <link name="right_gripper">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
      <mass value="0.0001"/>
      <inertia ixx="0.0" ixy="0.0" ixz="0.0" iyy="0.0" iyz="0.0" izz="0.0"/>
    </inertial>
  </link>
  <joint name="collision_head_1" type="fixed">
    <parent link="base"/>
    <child link="collision_head_link_1"/>
    <origin xyz="0.11 0.0 0.75" rpy="0.0 -0.0 0.0"/>
    <axis xyz="1.0 0.0 0.0"/>
  </joint>
  <joint name="collision_head_2" type="fixed">
    <parent link="base"/>
    <child link="collision_head_link_2"/>
    <origin xyz="0.11 0.0 0.75" rpy="0.0 -0.0 0.0"/>
    <axis xyz="1.0 0.0 0.0"/>
  </joint>
  <joint name="dummy" type="fixed">
    <parent link="head"/>
    <child link="dummyhead1"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="1.0 0.0 0.0"/>
  </joint>
  <joint name="torso_t0" type="fixed">
    <parent link="base"/>
    <child link="torso"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="1.0 0.0 0.0"/>
    <limit effort="50000.0" velocity="10000.0" lower="-3.01" upper="3.01"/>
  </joint>
  <joint name="left_torso_itb_fixed" type="fixed">
    <parent link="torso"/>
    <child link="left_torso_itb"/>
    <origin xyz="-0.08897 0.15593 0.389125" rpy="1.5707963267997933 9.265358979305727e-05 3.141592653589793"/>
    <axis xyz="1.0 0.0 0.0"/>
  </joint>
  <joint name="right_torso_itb_fixed" type="fixed">
    <parent link="torso"/>
    <child link="right_torso_itb"/>
    <origin xyz="-0.08897 -0.15593 0.389125" rpy="1.57079632679 -0.0 0.0"/>
    <axis xyz="1.0 0.0 0.0"/>
  </joint>
  <joint name="head_pan" type="revolute">
    <parent link="torso"/>
    <child link="head"/>
    <origin xyz="0.06 0.0 0.686" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="50000.0" velocity="10000.0" lower="-1.3963" upper="1.3963"/>
    <dynamics damping="0.7" friction="0.0"/>
  </joint>
  <joint name="head_nod" type="fixed">
    <parent link="head"/>
    <child link="screen"/>
    <origin xyz="0.1227 0.0 0.0" rpy="1.75057 -0.0 1.57079632679"/>
    <axis xyz="1.0 0.0 0.0"/>
  </joint>
  <joint name="head_camera_joint" type="fixed">
    <parent link="head"/>
    <child link="head_camera_link"/>
    <origin xyz="0.12839 0.0 0.06368" rpy="1.75057 -0.0 1.57079632679"/>
    <axis xyz="1.0 0.0 0.0"/>
  </joint>
  <joint name="display_joint" type="fixed">
    <parent link="screen"/>
    <child link="display"/>
    <origin xyz="0.0 -0.016 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="1.0 0.0 0.0"/>
  </joint>
  <joint name="sonar_s0" type="fixed">
    <parent link="torso"/>
    <child link="sonar_ring"/>
    <origin xyz="0.0947 0.0 0.817" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
  </joint>
  <joint name="right_torso_arm_mount" type="fixed">
    <parent link="torso"/>
    <child link="right_arm_mount"/>
    <origin xyz="0.024645 -0.219645 0.118588" rpy="0.0 -0.0 -0.7854"/>
    <axis xyz="1.0 0.0 0.0"/>
  </joint>
  <joint name="right_s0" type="revolute">
    <parent link="right_arm_mount"/>
    <child link="right_upper_shoulder"/>
    <origin xyz="0.055695 0.0 0.011038" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="50.0" velocity="1.5" lower="-1.70167993878" upper="1.70167993878"/>
    <dynamics damping="0.7" friction="0.0"/>
  </joint>
  <joint name="right_s1" type="revolute">
    <parent link="right_upper_shoulder"/>
    <child link="right_lower_shoulder"/>
    <origin xyz="0.069 0.0 0.27035" rpy="-1.57079632679 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="50.0" velocity="1.5" lower="-2.147" upper="1.047"/>
    <dynamics damping="0.7" friction="0.0"/>
  </joint>
  <joint name="right_e0" type="revolute">
    <parent link="right_lower_shoulder"/>
    <child link="right_upper_elbow"/>
    <origin xyz="0.102 0.0 0.0" rpy="1.57079632679 -0.0 1.57079632679"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="50.0" velocity="1.5" lower="-3.05417993878" upper="3.05417993878"/>
    <dynamics damping="0.7" friction="0.0"/>
  </joint>
  <joint name="right_e0_fixed" type="fixed">
    <parent link="right_lower_shoulder"/>
    <child link="right_upper_elbow_visual"/>
    <origin xyz="0.107 0.0 0.0" rpy="1.57079632679 -0.0 1.57079632679"/>
    <axis xyz="0.0 0.0 1.0"/>
  </joint>
  <joint name="right_e1" type="revolute">
    <parent link="right_upper_elbow"/>
    <child link="right_lower_elbow"/>
    <origin xyz="0.069 0.0 0.26242" rpy="-1.57079632679 -1.57079632679 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="50.0" velocity="1.5" lower="-0.05" upper="2.618"/>
    <dynamics damping="0.7" friction="0.0"/>
  </joint>
  <joint name="right_w0" type="revolute">
    <parent link="right_lower_elbow"/>
    <child link="right_upper_forearm"/>
    <origin xyz="0.10359 0.0 0.0" rpy="1.57079632679 -0.0 1.57079632679"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="15.0" velocity="4.0" lower="-3.059" upper="3.059"/>
    <dynamics damping="0.7" friction="0.0"/>
  </joint>
  <joint name="right_w0_fixed" type="fixed">
    <parent link="right_lower_elbow"/>
    <child link="right_upper_forearm_visual"/>
    <origin xyz="0.088 0.0 0.0" rpy="1.57079632679 -0.0 1.57079632679"/>
    <axis xyz="0.0 0.0 1.0"/>
  </joint>
  <joint name="right_w0_to_itb_fixed" type="fixed">
    <parent link="right_upper_forearm"/>
    <child link="right_arm_itb"/>
    <origin xyz="-0.0565 0.0 0.12" rpy="-1.57079632679 -0.0 1.57079632679"/>
    <axis xyz="0.0 0.0 1.0"/>
  </joint>
  <joint name="right_w1" type="revolute">
    <parent link="right_upper_forearm"/>
    <child link="right_lower_forearm"/>
    <origin xyz="0.01 0.0 0.2707" rpy="-1.57079632679 -1.57079632679 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="15.0" velocity="4.0" lower="-1.57079632679" upper="2.094"/>
    <dynamics damping="0.7" friction="0.0"/>
  </joint>
  <joint name="right_w2" type="revolute">
    <parent link="right_lower_forearm"/>
    <child link="right_wrist"/>
    <origin xyz="0.115975 0.0 0.0" rpy="1.57079632679 -0.0 1.57079632679"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="15.0" velocity="4.0" lower="-3.059" upper="3.059"/>
    <dynamics damping="0.7" friction="0.0"/>
  </joint>
  <joint name="right_hand_joint" type="fixed">
    <parent link="right_wrist"/>
    <child link="right_hand_link"/>
    <origin xyz="0.0 0.0 0.11355" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
  </joint>
  <joint name="right_hand_camera_joint" type="fixed">
    <parent link="right_hand_link"/>
    <child link="right_hand_camera_link"/>
    <origin xyz="0.03825 0.012 0.015355" rpy="0.0 -0.0 -1.57079633"/>
    <axis xyz="1.0 0.0 0.0"/>
  </joint>
  <joint name="right_hand_camera_axis_joint" type="fixed">
    <parent link="right_hand_link"/>
    <child link="right_hand_camera_axis_link"/>
    <origin xyz="0.03825 0.012 0.015355" rpy="0.0 -0.0 0.0"/>
    <axis xyz="1.0 0.0 0.0"/>
  </joint>
  <joint name="right_hand_range_joint" type="fixed">
    <parent link="right_hand_link"/>
    <child link="right_hand_range_link"/>
    <origin xyz="0.032 -0.020245 0.0288" rpy="0.0 -1.57079632679 -1.57079632679"/>
    <axis xyz="1.0 0.0 0.0"/>
  </joint>
  <joint name="right_hand_accelerometer_joint" type="fixed">
    <parent link="right_hand_link"/>
    <child link="right_hand_accelerometer_link"/>
    <origin xyz="0.00198 0.000133 -0.0146" rpy="0.0 -0.0 0.0"/>
    <axis xyz="1.0 0.0 0.0"/>
  </joint>
  <joint name="left_torso_arm_mount" type="fixed">
    <parent link="torso"/>
    <child link="left_arm_mount"/>
    <origin xyz="0.024645 0.219645 0.118588" rpy="0.0 -0.0 0.7854"/>
    <axis xyz="1.0 0.0 0.0"/>
  </joint>
  <joint name="left_s0" type="revolute">
    <parent link="left_arm_mount"/>
    <child link="left_upper_shoulder"/>
    <origin xyz="0.055695 0.0 0.011038" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="50.0" velocity="1.5" lower="-1.70167993878" upper="1.70167993878"/>
    <dynamics damping="0.7" friction="0.0"/>
  </joint>
  <joint name="left_s1" type="revolute">
    <parent link="left_upper_shoulder"/>
    <child link="left_lower_shoulder"/>
    <origin xyz="0.069 0.0 0.27035" rpy="-1.57079632679 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="50.0" velocity="1.5" lower="-2.147" upper="1.047"/>
    <dynamics damping="0.7" friction="0.0"/>
  </joint>
  <joint name="left_e0" type="revolute">
    <parent link="left_lower_shoulder"/>
    <child link="left_upper_elbow"/>
    <origin xyz="0.102 0.0 0.0" rpy="1.57079632679 -0.0 1.57079632679"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="50.0" velocity="1.5" lower="-3.05417993878" upper="3.05417993878"/>
    <dynamics damping="0.7" friction="0.0"/>
  </joint>
  <joint name="left_e0_fixed" type="fixed">
    <parent link="left_lower_shoulder"/>
    <child link="left_upper_elbow_visual"/>
    <origin xyz="0.107 0.0 0.0" rpy="1.57079632679 -0.0 1.57079632679"/>
    <axis xyz="0.0 0.0 1.0"/>
  </joint>
  <joint name="left_e1" type="revolute">
    <parent link="left_upper_elbow"/>
    <child link="left_lower_elbow"/>
    <origin xyz="0.069 0.0 0.26242" rpy="-1.57079632679 -1.57079632679 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="50.0" velocity="1.5" lower="-0.05" upper="2.618"/>
    <dynamics damping="0.7" friction="0.0"/>
  </joint>
  <joint name="left_w0" type="revolute">
    <parent link="left_lower_elbow"/>
    <child link="left_upper_forearm"/>
    <origin xyz="0.10359 0.0 0.0" rpy="1.57079632679 -0.0 1.57079632679"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="15.0" velocity="4.0" lower="-3.059" upper="3.059"/>
    <dynamics damping="0.7" friction="0.0"/>
  </joint>
  <joint name="left_w0_fixed" type="fixed">
    <parent link="left_lower_elbow"/>
    <child link="left_upper_forearm_visual"/>
    <origin xyz="0.088 0.0 0.0" rpy="1.57079632679 -0.0 1.57079632679"/>
    <axis xyz="0.0 0.0 1.0"/>
  </joint>
  <joint name="left_w0_to_itb_fixed" type="fixed">
    <parent link="left_upper_forearm"/>
    <child link="left_arm_itb"/>
    <origin xyz="-0.0565 0.0 0.12" rpy="-1.57079632679 -0.0 1.57079632679"/>
    <axis xyz="0.0 0.0 1.0"/>
  </joint>
  <joint name="left_w1" type="revolute">
    <parent link="left_upper_forearm"/>
    <child link="left_lower_forearm"/>
    <origin xyz="0.01 0.0 0.2707" rpy="-1.57079632679 -1.57079632679 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="15.0" velocity="4.0" lower="-1.57079632679" upper="2.094"/>
    <dynamics damping="0.7" friction="0.0"/>
  </joint>
  <joint name="left_w2" type="revolute">
    <parent link="left_lower_forearm"/>
    <child link="left_wrist"/>
    <origin xyz="0.115975 0.0 0.0" rpy="1.57079632679 -0.0 1.57079632679"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="15.0" velocity="4.0" lower="-3.059" upper="3.059"/>
    <dynamics damping="0.7" friction="0.0"/>
  </joint>
  <joint name="left_hand_joint" type="fixed">
    <parent link="left_wrist"/>
    <child link="left_hand_link"/>
    <origin xyz="0.0 0.0 0.11355" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
  </joint>
  <joint name="left_hand_camera_joint" type="fixed">
    <parent link="left_hand_link"/>
    <child link="left_hand_camera_link"/>
    <origin xyz="0.03825 0.012 0.015355" rpy="0.0 -0.0 -1.57079633"/>
    <axis xyz="1.0 0.0 0.0"/>
  </joint>
  <joint name="left_hand_camera_axis_joint" type="fixed">
    <parent link="left_hand_link"/>
    <child link="left_hand_camera_axis_link"/>
    <origin xyz="0.03825 0.012 0.015355" rpy="0.0 -0.0 0.0"/>
    <axis xyz="1.0 0.0 0.0"/>
  </joint>
  <joint name="left_hand_range_joint" type="fixed">
    <parent link="left_hand_link"/>
    <child link="left_hand_range_link"/>
    <origin xyz="0.032 -0.020245 0.0288" rpy="0.0 -1.57079632679 -1.57079632679"/>
    <axis xyz="1.0 0.0 0.0"/>
  </joint>
  <joint name="left_hand_accelerometer_joint" type="fixed">
    <parent link="left_hand_link"/>
    <child link="left_hand_accelerometer_link"/>
    <origin xyz="0.00198 0.000133 -0.0146" rpy="0.0 -0.0 0.0"/>
    <axis xyz="1.0 0.0 0.0"/>
  </joint>
  <joint name="pedestal_fixed" type="fixed">
    <parent link="torso"/>
    <child link="pedestal"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="1.0 0.0 0.0"/>
  </joint>
  <joint name="l_gripper_l_finger_tip_joint" type="fixed">
    <parent link="l_gripper_l_finger"/>
    <child link="l_gripper_l_finger_tip"/>
    <origin xyz="0.0 0.01725 0.1127" rpy="0.0 -0.0 0.0"/>
    <axis xyz="1.0 0.0 0.0"/>
  </joint>
  <joint name="l_gripper_r_finger_tip_joint" type="fixed">
    <parent link="l_gripper_r_finger"/>
    <child link="l_gripper_r_finger_tip"/>
    <origin xyz="0.0 -0.01725 0.1127" rpy="0.0 -0.0 0.0"/>
    <axis xyz="1.0 0.0 0.0"/>
  </joint>
  <joint name="left_gripper_base_joint" type="fixed">
    <parent link="left_hand_link"/>
    <child link="left_gripper_base_link"/>
    <origin xyz="0.0 0.0 0.025" rpy="0.0 -0.0 0.0"/>
    <axis xyz="1.0 0.0 0.0"/>
  </joint>
  <joint name="left_endpoint" type="fixed">
    <parent link="left_gripper_base_link"/>
    <child link="left_gripper"/>
    <origin xyz="0.0 0.0 0.1327" rpy="0.0 -0.0 0.0"/>
    <axis xyz="1.0 0.0 0.0"/>
  </joint>
  <joint name="l_gripper_l_finger_joint" type="prismatic">
    <parent link="left_gripper_base_link"/>
    <child link="l_gripper_l_finger"/>
    <origin xyz="0.0 -0.0015 0.02" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit effort="20.0" velocity="5.0" lower="0.0" upper="0.020833"/>
    <dynamics damping="0.7" friction="0.0"/>
  </joint>
  <joint name="l_gripper_r_finger_joint" type="prismatic">
    <parent link="left_gripper_base_link"/>
    <child link="l_gripper_r_finger"/>
    <origin xyz="0.0 0.0015 0.02" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit effort="20.0" velocity="5.0" lower="-0.020833" upper="0.0"/>
    <dynamics damping="0.7" friction="0.0"/>
  </joint>
  <joint name="r_gripper_l_finger_tip_joint" type="fixed">
    <parent link="r_gripper_l_finger"/>
    <child link="r_gripper_l_finger_tip"/>
    <origin xyz="0.0 0.01725 0.1127" rpy="0.0 -0.0 0.0"/>
    <axis xyz="1.0 0.0 0.0"/>
  </joint>
  <joint name="r_gripper_r_finger_tip_joint" type="fixed">
    <parent link="r_gripper_r_finger"/>
    <child link="r_gripper_r_finger_tip"/>
    <origin xyz="0.0 -0.01725 0.1127" rpy="0.0 -0.0 0.0"/>
    <axis xyz="1.0 0.0 0.0"/>
  </joint>
  <joint name="right_gripper_base_joint" type="fixed">
    <parent link="right_hand_link"/>
    <child link="right_gripper_base_link"/>
    <origin xyz="0.0 0.0 0.025" rpy="0.0 -0.0 0.0"/>
    <axis xyz="1.0 0.0 0.0"/>
  </joint>
  <joint name="right_endpoint" type="fixed">
    <parent link="right_gripper_base_link"/>
    <child link="right_gripper"/>
    <origin xyz="0.0 0.0 0.1327" rpy="0.0 -0.0 0.0"/>
    <axis xyz="1.0 0.0 0.0"/>
  </joint>
  <joint name="r_gripper_l_finger_joint" type="prismatic">
    <parent link="right_gripper_base_link"/>
    <child link="r_gripper_l_finger"/>
    <origin xyz="0.0 -0.0015 0.02" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit effort="20.0" velocity="5.0" lower="0.0" upper="0.020833"/>
    <dynamics damping="0.7" friction="0.0"/>
  </joint>
  <joint name="r_gripper_r_finger_joint" type="prismatic">
    <parent link="right_gripper_base_link"/>
    <child link="r_gripper_r_finger"/>
    <origin xyz="0.0 0.0015 0.02" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit effort="20.0" velocity="5.0" lower="-0.020833" upper="0.0"/>
    <dynamics damping="0.7" friction="0.0"/>
  </joint>
</robot>
