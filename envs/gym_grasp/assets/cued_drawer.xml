<!-- CuedDrawer: one cabinet with two drawers side by side (left y = +0.1, right y = -0.1), the
     same bar handles as OpenDrawer. Two cue lamps on the cabinet show the cued drawer while the cue
     is on (visual only; the policy sees the `cue` observation). -->
<mujoco model="cued_drawer">
  <include file="common.xml"/>
  <include file="robot.xml"/>
  <worldbody>
    <body name="cabinet" pos="0.88 0 0">
      <geom type="box" size="0.18 0.21 0.005" pos="0 0 0.295" contype="8" conaffinity="0" rgba="0.6 0.45 0.3 1"/>
      <geom type="box" size="0.18 0.005 0.15" pos="0 0.205 0.15" contype="8" conaffinity="0" rgba="0.6 0.45 0.3 1"/>
      <geom type="box" size="0.18 0.005 0.15" pos="0 -0.205 0.15" contype="8" conaffinity="0" rgba="0.6 0.45 0.3 1"/>
      <geom type="box" size="0.18 0.005 0.15" pos="0 0 0.15" contype="8" conaffinity="0" rgba="0.6 0.45 0.3 1"/>
      <geom type="box" size="0.005 0.21 0.15" pos="0.175 0 0.15" contype="8" conaffinity="0" rgba="0.6 0.45 0.3 1"/>
      <geom name="cue_left" type="sphere" size="0.025" pos="-0.18 0.1 0.33" contype="0" conaffinity="0" rgba="0.2 0.2 0.2 1"/>
      <geom name="cue_right" type="sphere" size="0.025" pos="-0.18 -0.1 0.33" contype="0" conaffinity="0" rgba="0.2 0.2 0.2 1"/>
    </body>
    <body name="drawer_left" pos="0.7 0.1 0.15">
      <inertial pos="0.16 0 0" mass="1.0" diaginertia="0.015 0.015 0.015"/>
      <joint name="drawer_left_slide" type="slide" axis="-1 0 0" range="0 0.32" damping="8" frictionloss="1"/>
      <geom type="box" size="0.01 0.095 0.14" contype="1" conaffinity="1" rgba="0.75 0.6 0.4 1"/>
      <geom type="box" size="0.16 0.09 0.005" pos="0.17 0 -0.12" contype="0" conaffinity="0" rgba="0.7 0.55 0.35 1"/>
      <geom type="capsule" size="0.008" fromto="-0.01 0.058 0 -0.1 0.058 0" contype="1" conaffinity="1" rgba="0.8 0.8 0.82 1"/>
      <geom type="capsule" size="0.008" fromto="-0.01 -0.058 0 -0.1 -0.058 0" contype="1" conaffinity="1" rgba="0.8 0.8 0.82 1"/>
      <geom type="capsule" size="0.012" fromto="-0.1 0.072 0 -0.1 -0.072 0" contype="1" conaffinity="1" rgba="0.8 0.8 0.82 1"/>
      <site name="drawer_left_handle" pos="-0.1 0 0" size="0.005" group="4"/>
    </body>
    <body name="drawer_right" pos="0.7 -0.1 0.15">
      <inertial pos="0.16 0 0" mass="1.0" diaginertia="0.015 0.015 0.015"/>
      <joint name="drawer_right_slide" type="slide" axis="-1 0 0" range="0 0.32" damping="8" frictionloss="1"/>
      <geom type="box" size="0.01 0.095 0.14" contype="1" conaffinity="1" rgba="0.75 0.6 0.4 1"/>
      <geom type="box" size="0.16 0.09 0.005" pos="0.17 0 -0.12" contype="0" conaffinity="0" rgba="0.7 0.55 0.35 1"/>
      <geom type="capsule" size="0.008" fromto="-0.01 0.058 0 -0.1 0.058 0" contype="1" conaffinity="1" rgba="0.8 0.8 0.82 1"/>
      <geom type="capsule" size="0.008" fromto="-0.01 -0.058 0 -0.1 -0.058 0" contype="1" conaffinity="1" rgba="0.8 0.8 0.82 1"/>
      <geom type="capsule" size="0.012" fromto="-0.1 0.072 0 -0.1 -0.072 0" contype="1" conaffinity="1" rgba="0.8 0.8 0.82 1"/>
      <site name="drawer_right_handle" pos="-0.1 0 0" size="0.005" group="4"/>
    </body>
  </worldbody>
</mujoco>
