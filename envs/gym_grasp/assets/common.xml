<!-- Shared by every task scene: physics options, table, light, camera. The env sets the
     timestep again from code (PHYSICS_DT); the table top is z = 0 and the arm base sits on it. -->
<mujoco>
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005555555555555556" integrator="implicitfast" cone="pyramidal" iterations="30" ls_iterations="10"/>
  <visual>
    <global offwidth="640" offheight="480"/>
    <!-- No shadows and no multisampling: videos render in software (Mesa llvmpipe) on CPU machines,
         where 4x multisampling more than doubles a 256 x 256 frame's cost (a PourCup step with
         its frame: 51-61 -> 21 ms). -->
    <quality shadowsize="0" offsamples="0"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.82 0.8 0.76" rgb2="0.74 0.72 0.68" width="256" height="256"/>
    <material name="table" texture="grid" texrepeat="8 8"/>
  </asset>
  <worldbody>
    <light pos="0.4 -0.6 1.6" dir="0 0.4 -1" diffuse="0.8 0.8 0.8"/>
    <light pos="0.4 0.6 1.6" dir="0 -0.4 -1" diffuse="0.4 0.4 0.4"/>
    <geom name="table" type="box" size="1.0 0.8 0.02" pos="0.4 0 -0.02" material="table" contype="1" conaffinity="1"/>
    <body name="look_target" pos="0.6 0 0.15"/>
    <camera name="front" pos="0.3 -0.95 0.65" mode="targetbody" target="look_target"/>
  </worldbody>
</mujoco>
