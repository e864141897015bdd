<!--
  The locogen Ant, robot only: a gym-style Ant (sphere torso, four two-segment capsule legs, eight
  motors) with a velocimeter and a gyro at the torso. There is no floor, light, goal or free joint:
  whatever uses the robot adds them. locogen_suite.locogen_ant assembles the suite's model from
  this file and locogen_arena.xml, and locogen_suite.walkers.Ant attaches it to composer arenas.

  Geometry, masses, joint ranges, armature and damping follow the classic gym Ant so that results
  are comparable (see BUILD_NOTES.md). Names carry no prefix: locogen_suite's Physics reads them as
  they are here.
-->
<mujoco model="ant">
  <!-- Radians, as composer arenas (and so dm_control's own walkers) have them: an attached model's
       angles are read in its arena's unit. -->
  <compiler angle="radian"/>
  <include file="./common/materials.xml"/>

  <default>
    <!-- Hips turn +-30 degrees (0.5236 rad) about the vertical; ankles bend between 30 and 70
         degrees (0.5236 and 1.2217 rad), as in gym's Ant. -->
    <joint type="hinge" limited="true" armature="1" damping="1"/>
    <!-- Body geoms collide with the floor only (conaffinity 0), as in gym's Ant. -->
    <geom type="capsule" size="0.08" condim="3" density="5" friction="1 0.5 0.5" margin="0.01"
          contype="1" conaffinity="0" material="self"/>
    <motor ctrllimited="true" ctrlrange="-1 1" gear="150"/>
  </default>

  <worldbody>
    <!-- At the origin, so that the free joint an arena gives the torso has the torso's position
         and velocity, as the suite's Physics reads them. -->
    <body name="torso">
      <geom name="torso" type="sphere" size="0.25"/>
      <site name="torso" size="0.05" rgba="0 0 0 0"/>

      <geom name="front_left_aux" fromto="0 0 0 0.2 0.2 0"/>
      <body name="front_left_thigh" pos="0.2 0.2 0">
        <joint name="front_left_hip" axis="0 0 1" range="-0.5235987755982988 0.5235987755982988"/>
        <geom name="front_left_thigh" fromto="0 0 0 0.2 0.2 0"/>
        <body name="front_left_shin" pos="0.2 0.2 0">
          <joint name="front_left_ankle" axis="-1 1 0"
                 range="0.5235987755982988 1.2217304763960306"/>
          <geom name="front_left_shin" fromto="0 0 0 0.4 0.4 0" material="effector"/>
        </body>
      </body>

      <geom name="front_right_aux" fromto="0 0 0 -0.2 0.2 0"/>
      <body name="front_right_thigh" pos="-0.2 0.2 0">
        <joint name="front_right_hip" axis="0 0 1" range="-0.5235987755982988 0.5235987755982988"/>
        <geom name="front_right_thigh" fromto="0 0 0 -0.2 0.2 0"/>
        <body name="front_right_shin" pos="-0.2 0.2 0">
          <joint name="front_right_ankle" axis="1 1 0"
                 range="-1.2217304763960306 -0.5235987755982988"/>
          <geom name="front_right_shin" fromto="0 0 0 -0.4 0.4 0" material="effector"/>
        </body>
      </body>

      <geom name="back_left_aux" fromto="0 0 0 -0.2 -0.2 0"/>
      <body name="back_left_thigh" pos="-0.2 -0.2 0">
        <joint name="back_left_hip" axis="0 0 1" range="-0.5235987755982988 0.5235987755982988"/>
        <geom name="back_left_thigh" fromto="0 0 0 -0.2 -0.2 0"/>
        <body name="back_left_shin" pos="-0.2 -0.2 0">
          <joint name="back_left_ankle" axis="-1 1 0"
                 range="-1.2217304763960306 -0.5235987755982988"/>
          <geom name="back_left_shin" fromto="0 0 0 -0.4 -0.4 0" material="effector"/>
        </body>
      </body>

      <geom name="back_right_aux" fromto="0 0 0 0.2 -0.2 0"/>
      <body name="back_right_thigh" pos="0.2 -0.2 0">
        <joint name="back_right_hip" axis="0 0 1" range="-0.5235987755982988 0.5235987755982988"/>
        <geom name="back_right_thigh" fromto="0 0 0 0.2 -0.2 0"/>
        <body name="back_right_shin" pos="0.2 -0.2 0">
          <joint name="back_right_ankle" axis="1 1 0"
                 range="0.5235987755982988 1.2217304763960306"/>
          <geom name="back_right_shin" fromto="0 0 0 0.4 -0.4 0" material="effector"/>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="front_left_hip" joint="front_left_hip"/>
    <motor name="front_left_ankle" joint="front_left_ankle"/>
    <motor name="front_right_hip" joint="front_right_hip"/>
    <motor name="front_right_ankle" joint="front_right_ankle"/>
    <motor name="back_left_hip" joint="back_left_hip"/>
    <motor name="back_left_ankle" joint="back_left_ankle"/>
    <motor name="back_right_hip" joint="back_right_hip"/>
    <motor name="back_right_ankle" joint="back_right_ankle"/>
  </actuator>

  <sensor>
    <velocimeter name="torso_velocimeter" site="torso"/>
    <gyro name="torso_gyro" site="torso"/>
  </sensor>
</mujoco>
