<?xml version="1.0"?>
<!-- A five-bar written the way Gepetto's example-parallel-robots are (our own geometry, for
     redres's tests): motors about z at (-0.1, 0, 0) and (0.1, 0, 0), proximal links 0.15 m,
     distal links 0.2 m. At the neutral configuration both legs point outward along x, so the
     loop is open by 0.5 m and cannot close with the motors at 0: the home is mounted. Each
     distal end carries a revolute "closing" joint; robot.yaml welds their two links (a 6D cut
     between two revolute joints: one idle, gauge freedom). Joints give no position limits
     (<limit effort velocity> only), as theirs do. -->
<robot name="gepetto_five_bar">
  <link name="base"/>
  <link name="proximal1"/>
  <link name="distal1"/>
  <link name="cut1"/>
  <link name="effector"/>
  <link name="proximal2"/>
  <link name="distal2"/>
  <link name="cut2"/>
  <joint name="mot1" type="revolute">
    <origin xyz="-0.1 0 0" rpy="0 0 3.141592653589793"/>
    <parent link="base"/>
    <child link="proximal1"/>
    <axis xyz="0 0 1"/>
    <limit effort="1" velocity="20"/>
  </joint>
  <joint name="elbow1" type="revolute">
    <origin xyz="0.15 0 0" rpy="0 0 0"/>
    <parent link="proximal1"/>
    <child link="distal1"/>
    <axis xyz="0 0 1"/>
    <limit effort="1" velocity="20"/>
  </joint>
  <joint name="closing1" type="revolute">
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
    <parent link="distal1"/>
    <child link="cut1"/>
    <axis xyz="0 0 1"/>
    <limit effort="1" velocity="20"/>
  </joint>
  <joint name="effector_frame" type="fixed">
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
    <parent link="distal1"/>
    <child link="effector"/>
  </joint>
  <joint name="mot2" type="revolute">
    <origin xyz="0.1 0 0" rpy="0 0 0"/>
    <parent link="base"/>
    <child link="proximal2"/>
    <axis xyz="0 0 1"/>
    <limit effort="1" velocity="20"/>
  </joint>
  <joint name="elbow2" type="revolute">
    <origin xyz="0.15 0 0" rpy="0 0 0"/>
    <parent link="proximal2"/>
    <child link="distal2"/>
    <axis xyz="0 0 1"/>
    <limit effort="1" velocity="20"/>
  </joint>
  <joint name="closing2" type="revolute">
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
    <parent link="distal2"/>
    <child link="cut2"/>
    <axis xyz="0 0 1"/>
    <limit effort="1" velocity="20"/>
  </joint>
</robot>
