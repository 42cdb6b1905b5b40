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
      <origin xyz="0.02511547129348736 0.008611161064545174 0.20443247506922677" rpy="0.0 -0.0 0.0"/>
      <mass value="5.046811667363989"/>
      <inertia ixx="0.051791954889435866" ixy="0.001123318743756247" ixz="0.009672135308040876" iyy="0.03198328584079787" iyz="0.0011864258570859578" izz="0.0325163657223065"/>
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
      <origin xyz="0.0773053119125238 -0.0037893831470774612 -0.01591111262238878" rpy="0.0 -0.0 0.0"/>
      <mass value="2.975934733613661"/>
      <inertia ixx="0.013441086375006754" ixy="0.0001210573671022724" ixz="0.0007250141156472247" iyy="0.02531253451039791" iyz="-0.0001887453853285724" izz="0.016994803149969876"/>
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
      <origin xyz="-0.0031525590423879283 0.014304449250741848 0.18323960695828845" rpy="0.0 -0.0 0.0"/>
      <mass value="3.830893469585346"/>
      <inertia ixx="0.029402408738448432" ixy="-0.0007102241290578994" ixz="0.003793685181683897" iyy="0.029296778866849275" iyz="0.0004105074616611745" izz="0.011415875314872393"/>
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
      <origin xyz="0.038017566245092914 0.0029874964733966375 -0.010548405100879192" rpy="0.0 -0.0 0.0"/>
      <mass value="1.8452194891909193"/>
      <inertia ixx="0.006110388180675455" ixy="0.0002719709870873599" ixz="0.0006423428132724715" iyy="0.011207349591381616" iyz="-0.00012504527039629355" izz="0.007915746846193752"/>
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
      <origin xyz="0.0065127398654162985 0.008543314443928855 0.12953423550468593" rpy="0.0 -0.0 0.0"/>
      <mass value="2.321176556316851"/>
      <inertia ixx="0.016429621612428277" ixy="-0.0015294773786308138" ixz="0.0002479227953869099" iyy="0.015477397455037263" iyz="-0.0005862485872928489" izz="0.003605410327633644"/>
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
      <origin xyz="0.06507257481739173 0.0015482785021068953 -0.0067566620714828406" rpy="0.0 -0.0 0.0"/>
      <mass value="1.582257826340976"/>
      <inertia ixx="0.0035274687909906026" ixy="-0.0006991643518672853" ixz="-0.00026411470091448636" iyy="0.008070311837357347" iyz="0.0004154583000762861" izz="0.005476027739246305"/>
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
      <origin xyz="-0.0013782388917608825 0.01761379962205796 0.023900830015852897" rpy="0.0 -0.0 0.0"/>
      <mass value="0.3837258547677242"/>
      <inertia ixx="0.000264332565377903" ixy="-1.0913018073749412e-05" ixz="-3.769195447167712e-06" iyy="0.00023424816733634072" iyz="-1.1641810107770048e-05" izz="0.0003144802361515307"/>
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
      <origin xyz="-0.0016299081758242105 -0.0018624814852997915 -0.019906363003457623" rpy="0.0 -0.0 0.0"/>
      <mass value="0.1706687937100416"/>
      <inertia ixx="0.00017543276571316922" ixy="6.294750427824186e-07" ixz="3.5756360030522174e-05" iyy="0.00019487278309861426" iyz="-1.2895611384685083e-06" izz="0.00026861699274472676"/>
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
  <link name="left_lower_shoulder">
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
  <link name="left_upper_elbow">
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
  <link name="left_upper_forearm">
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
  <link name="left_wrist">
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
  <link name="left_hand_link">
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
      <origin xyz="-0.004441498965908066 0.0017745899043668792 0.013050832596530212" rpy="1.5707963267997933 -2.0682310711021444e-13 3.141592653589793"/>
      <mass value="0.2810595333988822"/>
      <inertia ixx="1.8340213755024175e-08" ixy="1.495736156499662e-10" ixz="-9.889874108295429e-11" iyy="3.479530609930824e-08" iyz="1.339259670122154e-10" izz="1.9913359554372214e-08"/>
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
