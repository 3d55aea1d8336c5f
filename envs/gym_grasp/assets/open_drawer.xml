<!-- OpenDrawer: a cabinet in front of the robot with one drawer; a bar handle on 10 cm standoffs.
     The cabinet is fixed furniture (collision bit 8: touched by the hand only), the drawer slides
     on a damped joint and collides with the hand only. -->
<mujoco model="open_drawer">
  <include file="common.xml"/>
  <include file="robot.xml"/>
  <worldbody>
    <body name="cabinet" pos="0.88 0 0">
      <geom type="box" size="0.18 0.2 0.005" pos="0 0 0.295" contype="8" conaffinity="0" rgba="0.6 0.45 0.3 1"/>
      <geom type="box" size="0.18 0.005 0.15" pos="0 0.195 0.15" contype="8" conaffinity="0" rgba="0.6 0.45 0.3 1"/>
      <geom type="box" size="0.18 0.005 0.15" pos="0 -0.195 0.15" contype="8" conaffinity="0" rgba="0.6 0.45 0.3 1"/>
      <geom type="box" size="0.005 0.2 0.15" pos="0.175 0 0.15" contype="8" conaffinity="0" rgba="0.6 0.45 0.3 1"/>
    </body>
    <body name="drawer" pos="0.7 0 0.15">
      <inertial pos="0.16 0 0" mass="1.5" diaginertia="0.02 0.02 0.02"/>
      <joint name="drawer_slide" type="slide" axis="-1 0 0" range="0 0.32" damping="8" frictionloss="1"/>
      <geom name="drawer_front" type="box" size="0.01 0.185 0.14" contype="1" conaffinity="1" rgba="0.75 0.6 0.4 1"/>
      <geom type="box" size="0.16 0.18 0.005" pos="0.17 0 -0.12" contype="0" conaffinity="0" rgba="0.7 0.55 0.35 1"/>
      <geom type="capsule" size="0.008" fromto="-0.01 0.06 0 -0.1 0.06 0" contype="1" conaffinity="1" rgba="0.8 0.8 0.82 1"/>
      <geom type="capsule" size="0.008" fromto="-0.01 -0.06 0 -0.1 -0.06 0" contype="1" conaffinity="1" rgba="0.8 0.8 0.82 1"/>
      <geom name="handle" type="capsule" size="0.012" fromto="-0.1 0.075 0 -0.1 -0.075 0" contype="1" conaffinity="1" rgba="0.8 0.8 0.82 1"/>
      <site name="handle" pos="-0.1 0 0" size="0.005" group="4"/>
    </body>
  </worldbody>
</mujoco>
