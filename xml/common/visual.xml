<!-- dm_control's suite/common/visual.xml (Apache-2.0, the dm_control authors), shipped beside
     locogen's models so that their ./common/ includes resolve when a model is loaded by path. -->
<mujoco>
  <visual>
    <headlight ambient=".4 .4 .4" diffuse=".8 .8 .8" specular="0.1 0.1 0.1"/>
    <map znear=".01"/>
    <quality shadowsize="2048"/>
  </visual>
</mujoco>
