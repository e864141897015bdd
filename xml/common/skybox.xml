<!-- dm_control's suite/common/skybox.xml (Apache-2.0, the dm_control authors), shipped beside
     locogen's models so that their ./common/ includes resolve when a model is loaded by path. -->
<mujoco>
  <asset>
      <texture name="skybox" type="skybox" builtin="gradient" rgb1=".4 .6 .8" rgb2="0 0 0"
               width="800" height="800" mark="random" markrgb="1 1 1"/>
  </asset>
</mujoco>
