<!--
  The locogen_ant domain's arena: a large plane, a light, the cameras, and a draggable goal marker
  that nothing collides with. locogen_suite.locogen_ant puts the robot of ant.xml into the `robot`
  body below to make the suite's model (written out as locogen_ant.xml).
-->
<mujoco model="locogen_arena">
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

  <worldbody>
    <light name="light" pos="0 0 6" dir="0 0 -1" directional="true"/>
    <!-- A plane collides everywhere; its size only sets what is drawn (100 m x 100 m). -->
    <geom name="floor" type="plane" size="50 50 .1" material="grid" contype="1" conaffinity="1"
          condim="3"/>

    <!-- Where the robot goes: the suite merges ant.xml's root body (the torso) into this body,
         which takes its name, and gives it a free joint. The height is high enough that no leg
         pose touches the floor. These cameras then follow the ant; camera 0 is the pixel
         wrappers' default. -->
    <body name="robot" pos="0 0 0.75">
      <camera name="tracking" mode="trackcom" pos="0 -4 2.5" xyaxes="1 0 0 0 .53 .85"/>
      <camera name="overhead" mode="trackcom" pos="0 0 6" xyaxes="1 0 0 0 1 0"/>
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
      <geom name="goal" type="cylinder" size="0.5 0.005" pos="0 0 0.005" material="target"
            contype="0" conaffinity="0"/>
      <geom name="goal_pole" type="cylinder" size="0.03 0.5" pos="0 0 0.5" material="target"
            contype="0" conaffinity="0"/>
    </body>
  </worldbody>
</mujoco>
