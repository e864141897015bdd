<!--
  locogen_ant: the model of the locogen_suite domain of that name, written out for loading by
  path. Do not edit: it is generated from ant.xml (the robot) and locogen_arena.xml (floor, light,
  cameras, goal) by locogen_suite.locogen_ant.get_model_and_assets(), which the tasks build their
  model with. Edit those, then rewrite this file with the command in
  tests/locogen_suite/test_model_files.py, which checks that it is up to date.
-->
<mujoco model="locogen_ant">
  <compiler angle="radian"/>
  <include file="./common/skybox.xml"/>
  <include file="./common/visual.xml"/>
  <include file="./common/materials.xml"/>
  <!-- 0.01 s x 5 substeps = the 0.05 s control step of the original study. Euler is enough: MuJoCo
       integrates joint damping implicitly under Euler, and RK4 costs 4x (see BUILD_NOTES.md). -->
  <option timestep="0.01" integrator="Euler"/>
  <visual>
    <map znear=".01" zfar="200"/>
    <global offwidth="640" offheight="480"/>
  </visual>
  <default>
    <!-- Hips turn +-30 degrees (0.5236 rad) about the vertical; ankles bend between 30 and 70
         degrees (0.5236 and 1.2217 rad), as in gym's Ant. -->
    <joint type="hinge" limited="true" armature="1" damping="1"/>
    <!-- Body geoms collide with the floor only (conaffinity 0), as in gym's Ant. -->
    <geom type="capsule" size="0.08" condim="3" density="5" friction="1 0.5 0.5" margin="0.01" contype="1" conaffinity="0" material="self"/>
    <motor ctrllimited="true" ctrlrange="-1 1" gear="150"/>
  </default>
  <worldbody>
    <light name="light" pos="0 0 6" dir="0 0 -1" directional="true"/>
    <!-- A plane collides everywhere; its size only sets what is drawn (100 m x 100 m). -->
    <geom name="floor" type="plane" size="50 50 .1" material="grid" contype="1" conaffinity="1" condim="3"/>
    <!-- Where the robot goes: the suite merges ant.xml's root body (the torso) into this body,
         which takes its name, and gives it a free joint. The height is high enough that no leg
         pose touches the floor. These cameras then follow the ant; camera 0 is the pixel
         wrappers' default. -->
    <body name="torso" pos="0 0 0.75">
      <freejoint name="root"/>
      <camera name="tracking" mode="trackcom" pos="0 -4 2.5" xyaxes="1 0 0 0 .53 .85"/>
      <camera name="overhead" mode="trackcom" pos="0 0 6" xyaxes="1 0 0 0 1 0"/>
      <geom name="torso" type="sphere" size="0.25"/>
      <site name="torso" size="0.05" rgba="0 0 0 0"/>
      <geom name="front_left_aux" fromto="0 0 0 0.2 0.2 0"/>
      <body name="front_left_thigh" pos="0.2 0.2 0">
        <joint name="front_left_hip" axis="0 0 1" range="-0.5235987755982988 0.5235987755982988"/>
        <geom name="front_left_thigh" fromto="0 0 0 0.2 0.2 0"/>
        <body name="front_left_shin" pos="0.2 0.2 0">
          <joint name="front_left_ankle" axis="-1 1 0" range="0.5235987755982988 1.2217304763960306"/>
          <geom name="front_left_shin" fromto="0 0 0 0.4 0.4 0" material="effector"/>
        </body>
      </body>
      <geom name="front_right_aux" fromto="0 0 0 -0.2 0.2 0"/>
      <body name="front_right_thigh" pos="-0.2 0.2 0">
        <joint name="front_right_hip" axis="0 0 1" range="-0.5235987755982988 0.5235987755982988"/>
        <geom name="front_right_thigh" fromto="0 0 0 -0.2 0.2 0"/>
        <body name="front_right_shin" pos="-0.2 0.2 0">
          <joint name="front_right_ankle" axis="1 1 0" range="-1.2217304763960306 -0.5235987755982988"/>
          <geom name="front_right_shin" fromto="0 0 0 -0.4 0.4 0" material="effector"/>
        </body>
      </body>
      <geom name="back_left_aux" fromto="0 0 0 -0.2 -0.2 0"/>
      <body name="back_left_thigh" pos="-0.2 -0.2 0">
        <joint name="back_left_hip" axis="0 0 1" range="-0.5235987755982988 0.5235987755982988"/>
        <geom name="back_left_thigh" fromto="0 0 0 -0.2 -0.2 0"/>
        <body name="back_left_shin" pos="-0.2 -0.2 0">
          <joint name="back_left_ankle" axis="-1 1 0" range="-1.2217304763960306 -0.5235987755982988"/>
          <geom name="back_left_shin" fromto="0 0 0 -0.4 -0.4 0" material="effector"/>
        </body>
      </body>
      <geom name="back_right_aux" fromto="0 0 0 0.2 -0.2 0"/>
      <body name="back_right_thigh" pos="0.2 -0.2 0">
        <joint name="back_right_hip" axis="0 0 1" range="-0.5235987755982988 0.5235987755982988"/>
        <geom name="back_right_thigh" fromto="0 0 0 0.2 -0.2 0"/>
        <body name="back_right_shin" pos="0.2 -0.2 0">
          <joint name="back_right_ankle" axis="1 1 0" range="0.5235987755982988 1.2217304763960306"/>
          <geom name="back_right_shin" fromto="0 0 0 0.4 -0.4 0" material="effector"/>
        </body>
      </body>
    </body>
    <!-- Fixed top-down view of the region where goals are drawn. It sits in a body of its own
         after the robot because MuJoCo numbers the world body's cameras first, and camera 0
         must be the tracking camera. -->
    <body name="top_view">
      <camera name="top" pos="0 0 24" xyaxes="1 0 0 0 1 0" fovy="45"/>
    </body>
    <!-- The goal: a mocap body, so the viewer can drag it (double-click, then Ctrl+right-drag).
         contype/conaffinity 0: nothing ever collides with it. The disc's radius is the 0.5 m
         success radius of the goto task. -->
    <body name="goal" mocap="true" pos="3 0 0">
      <geom name="goal" type="cylinder" size="0.5 0.005" pos="0 0 0.005" material="target" contype="0" conaffinity="0"/>
      <geom name="goal_pole" type="cylinder" size="0.03 0.5" pos="0 0 0.5" material="target" contype="0" conaffinity="0"/>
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
