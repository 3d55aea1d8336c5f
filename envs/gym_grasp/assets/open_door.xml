<!-- OpenDoor: a door hinged on its left edge (seen from the robot) in a fixed frame, opening
     toward the robot, with a spring-returned lever handle on 8 cm standoffs. A latch (a joint
     equality holding the hinge, switched by the env) keeps the door shut until the lever is turned
     down by `LATCH_RELEASE` rad; it re-engages when the door is closed with the lever up. -->
<mujoco model="open_door">
  <include file="common.xml"/>
  <include file="robot.xml"/>
  <worldbody>
    <body name="frame" pos="0.73 0 0">
      <geom type="box" size="0.02 0.02 0.25" pos="0 0.235 0.25" contype="8" conaffinity="0" rgba="0.55 0.4 0.28 1"/>
      <geom type="box" size="0.02 0.02 0.25" pos="0 -0.235 0.25" contype="8" conaffinity="0" rgba="0.55 0.4 0.28 1"/>
      <geom type="box" size="0.02 0.255 0.02" pos="0 0 0.5" contype="8" conaffinity="0" rgba="0.55 0.4 0.28 1"/>
      <geom type="box" size="0.1 0.3 0.005" pos="0.08 0 0.005" contype="0" conaffinity="0" rgba="0.5 0.5 0.5 1"/>
    </body>
    <!-- hinge at the +y edge; positive angles swing the free edge toward the robot (-x) -->
    <body name="door" pos="0.72 0.21 0">
      <inertial pos="0 -0.2 0.24" mass="2.0" diaginertia="0.06 0.05 0.03"/>
      <joint name="door_hinge" type="hinge" axis="0 0 -1" range="0 1.7" damping="1.0" frictionloss="0.3"/>
      <geom name="door_panel" type="box" size="0.01 0.2 0.23" pos="0 -0.205 0.245" contype="1" conaffinity="1" rgba="0.78 0.68 0.5 1"/>
      <geom type="cylinder" size="0.012 0.04" pos="-0.05 -0.36 0.25" quat="0.7071 0 0.7071 0" contype="0" conaffinity="0" rgba="0.8 0.8 0.82 1"/>
      <body name="lever" pos="-0.09 -0.36 0.25">
        <inertial pos="0 0.05 0" mass="0.1" diaginertia="1e-4 1e-4 1e-4"/>
        <!-- turning down: the free end (+y) moves to -z -->
        <joint name="lever_hinge" type="hinge" axis="-1 0 0" range="0 0.8" stiffness="1.5" springref="-0.1" damping="0.02" solreflimit="0.005 1"/>
        <geom type="sphere" size="0.018" contype="1" conaffinity="1" rgba="0.8 0.8 0.82 1"/>
        <geom name="lever" type="capsule" size="0.011" fromto="0 0 0 0 0.12 0" contype="1" conaffinity="1" rgba="0.8 0.8 0.82 1"/>
        <site name="lever_grip" pos="0 0.07 0" size="0.005" group="4"/>
      </body>
    </body>
  </worldbody>
  <equality>
    <joint name="latch" joint1="door_hinge" polycoef="0 0 0 0 0" solref="0.005 1"/>
  </equality>
</mujoco>
