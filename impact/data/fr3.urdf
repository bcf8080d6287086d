<?xml version="1.0"?>
<!-- Franka Research 3 (FR3 v2): kinematics and dynamics for impact's planner, written from the published
     figures in shared/models/franka_fr3_v2/fr3v2_bodies.xml (MuJoCo Menagerie franka_fr3_v2, Apache-2.0).
     Bodies -> links, body pos/quat -> joint origins (rpy, XYZ fixed axes), inertials -> links' inertials with
     the principal inertia rotated into the link frame (about the centre of mass). No meshes.
     fr3_link8 is the flange (0.107 m along link7's z). Joint ranges here are the MJCF's mechanical ranges;
     impact's FR3 limits preset (impact/robot/limits.py) holds Franka's published, tighter, control limits;
     the velocity attributes are those published maxima (rad/s).
     Joint armature 0.195 kg m^2 (the MJCF's class default) is not expressible in URDF: impact/robot/presets.py
     applies it to the model. Checked at load: link masses and the flange pose (impact/robot/presets.py). -->
<robot name="fr3">
  <link name="fr3_link0">
    <inertial>
      <origin xyz="-0.0172 0.0004 0.0745" rpy="0 0 0"/>
      <mass value="3.85"/>
      <inertia ixx="0.00900002043" ixy="0" ixz="0.00200001563" iyy="0.0115" iyz="0" izz="0.00850001957"/>
    </inertial>
  </link>
  <link name="fr3_link1">
    <inertial>
      <origin xyz="-0.00458 0.027016 -0.0618" rpy="0 0 0"/>
      <mass value="2.4377"/>
      <inertia ixx="0.0232400417" ixy="0.000333006131" ixz="-0.000676001878" iyy="0.0214600048" iyz="0.00373901741" izz="0.00550000354"/>
    </inertial>
  </link>
  <joint name="fr3_joint1" type="revolute">
    <parent link="fr3_link0"/>
    <child link="fr3_link1"/>
    <origin xyz="0 0 0.333" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9007" upper="2.9007" effort="87.0" velocity="2.62"/>
    <dynamics damping="0.003" friction="0.2"/>
  </joint>
  <link name="fr3_link2">
    <inertial>
      <origin xyz="-0.003473 -0.168509 -0.010479" rpy="0 0 0"/>
      <mass value="2.2375"/>
      <inertia ixx="0.0190260383" ixy="0.00124100235" ixz="0.000499013282" iyy="0.00565999681" iyz="-0.00180399432" izz="0.0171139649"/>
    </inertial>
  </link>
  <joint name="fr3_joint2" type="revolute">
    <parent link="fr3_link1"/>
    <child link="fr3_link2"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.8361" upper="1.8361" effort="87.0" velocity="2.62"/>
    <dynamics damping="0.003" friction="0.2"/>
  </joint>
  <link name="fr3_link3">
    <inertial>
      <origin xyz="0.092968 0.01801 0.033533" rpy="0 0 0"/>
      <mass value="2.18579"/>
      <inertia ixx="0.010225017" ixy="0.00114396934" ixz="0.00349700252" iyy="0.0123980091" iyz="0.00215598243" izz="0.00687699393"/>
    </inertial>
  </link>
  <joint name="fr3_joint3" type="revolute">
    <parent link="fr3_link2"/>
    <child link="fr3_link3"/>
    <origin xyz="0 -0.316 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9007" upper="2.9007" effort="87.0" velocity="2.62"/>
    <dynamics damping="0.003" friction="0.2"/>
  </joint>
  <link name="fr3_link4">
    <inertial>
      <origin xyz="-0.068745 0.092947 0.011195" rpy="0 0 0"/>
      <mass value="2.17587"/>
      <inertia ixx="0.00887802034" ixy="-0.00374901864" ixz="0.0011390101" iyy="0.00762800967" iyz="-0.00046001211" izz="0.01029501"/>
    </inertial>
  </link>
  <joint name="fr3_joint4" type="revolute">
    <parent link="fr3_link3"/>
    <child link="fr3_link4"/>
    <origin xyz="0.0825 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.077" upper="-0.1169" effort="87.0" velocity="2.62"/>
    <dynamics damping="0.003" friction="0.2"/>
  </joint>
  <link name="fr3_link5">
    <inertial>
      <origin xyz="-0.004197 0.010257 -0.058103" rpy="0 0 0"/>
      <mass value="2.17482"/>
      <inertia ixx="0.0318740209" ixy="0.000134005579" ixz="-0.000265003667" iyy="0.0296739758" iyz="-0.00473399593" izz="0.00475100336"/>
    </inertial>
  </link>
  <joint name="fr3_joint5" type="revolute">
    <parent link="fr3_link4"/>
    <child link="fr3_link5"/>
    <origin xyz="-0.0825 0.384 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8763" upper="2.8763" effort="12.0" velocity="5.26"/>
    <dynamics damping="0.003" friction="0.2"/>
  </joint>
  <link name="fr3_link6">
    <inertial>
      <origin xyz="0.070958 -0.014137 -0.035324" rpy="0 0 0"/>
      <mass value="1.56762"/>
      <inertia ixx="0.00286000049" ixy="-0.000553001186" ixz="-0.000637999339" iyy="0.00391000135" iyz="-0.00024000025" izz="0.00452999816"/>
    </inertial>
  </link>
  <joint name="fr3_joint6" type="revolute">
    <parent link="fr3_link5"/>
    <child link="fr3_link6"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.4398" upper="4.6216" effort="12.0" velocity="4.18"/>
    <dynamics damping="0.003" friction="0.2"/>
  </joint>
  <link name="fr3_link7">
    <inertial>
      <origin xyz="0.008204 0.001156 0.061016" rpy="0 0 0"/>
      <mass value="0.682876"/>
      <inertia ixx="0.000899000179" ixy="5.91031401e-11" ixz="-1.29998468e-05" iyy="0.00109900201" iyz="-2.20000945e-05" izz="0.000701999809"/>
    </inertial>
  </link>
  <joint name="fr3_joint7" type="revolute">
    <parent link="fr3_link6"/>
    <child link="fr3_link7"/>
    <origin xyz="0.088 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0508" upper="3.0508" effort="12.0" velocity="5.26"/>
    <dynamics damping="0.003" friction="0.2"/>
  </joint>
  <link name="fr3_link8">
  </link>
  <joint name="fr3_joint8" type="fixed">
    <parent link="fr3_link7"/>
    <child link="fr3_link8"/>
    <origin xyz="0 0 0.107" rpy="0 0 0"/>
  </joint>
</robot>
