<!-- PourCup: a cup full of 30 particles (spheres that collide with the cup, bowl and table but
     not with each other or the hand, which keeps contacts few) and an empty bowl. The cup has a rigid
     flat bar handle (a plate) across its top (along y), which this hand can hook like the drawer's
     bar; the cup stands behind the bowl (seen from the robot) and is poured by tipping it over. Generated geometry: 12 wall segments per container. -->
<mujoco model="pour_cup">
  <include file="common.xml"/>
  <include file="robot.xml"/>
  <worldbody>
    <body name="cup" pos="0.62 0 0">
      <freejoint name="cup_free"/>
      <geom type="cylinder" size="0.0380 0.0025" pos="0 0 0.0025" contype="1" conaffinity="1" friction="1.0 0.005 0.0001" rgba="0.85 0.88 0.95 0.6" mass="0.012"/>
      <geom type="box" size="0.0025 0.0123 0.0350" pos="0.0355 0.0000 0.0350" quat="1.0000 0 0 0.0000" contype="1" conaffinity="1" friction="1.0 0.005 0.0001" rgba="0.85 0.88 0.95 0.6" mass="0.012"/>
      <geom type="box" size="0.0025 0.0123 0.0350" pos="0.0307 0.0177 0.0350" quat="0.9659 0 0 0.2588" contype="1" conaffinity="1" friction="1.0 0.005 0.0001" rgba="0.85 0.88 0.95 0.6" mass="0.012"/>
      <geom type="box" size="0.0025 0.0123 0.0350" pos="0.0178 0.0307 0.0350" quat="0.8660 0 0 0.5000" contype="1" conaffinity="1" friction="1.0 0.005 0.0001" rgba="0.85 0.88 0.95 0.6" mass="0.012"/>
      <geom type="box" size="0.0025 0.0123 0.0350" pos="0.0000 0.0355 0.0350" quat="0.7071 0 0 0.7071" contype="1" conaffinity="1" friction="1.0 0.005 0.0001" rgba="0.85 0.88 0.95 0.6" mass="0.012"/>
      <geom type="box" size="0.0025 0.0123 0.0350" pos="-0.0177 0.0307 0.0350" quat="0.5000 0 0 0.8660" contype="1" conaffinity="1" friction="1.0 0.005 0.0001" rgba="0.85 0.88 0.95 0.6" mass="0.012"/>
      <geom type="box" size="0.0025 0.0123 0.0350" pos="-0.0307 0.0177 0.0350" quat="0.2588 0 0 0.9659" contype="1" conaffinity="1" friction="1.0 0.005 0.0001" rgba="0.85 0.88 0.95 0.6" mass="0.012"/>
      <geom type="box" size="0.0025 0.0123 0.0350" pos="-0.0355 0.0000 0.0350" quat="0.0000 0 0 1.0000" contype="1" conaffinity="1" friction="1.0 0.005 0.0001" rgba="0.85 0.88 0.95 0.6" mass="0.012"/>
      <geom type="box" size="0.0025 0.0123 0.0350" pos="-0.0307 -0.0177 0.0350" quat="-0.2588 0 0 0.9659" contype="1" conaffinity="1" friction="1.0 0.005 0.0001" rgba="0.85 0.88 0.95 0.6" mass="0.012"/>
      <geom type="box" size="0.0025 0.0123 0.0350" pos="-0.0178 -0.0307 0.0350" quat="-0.5000 0 0 0.8660" contype="1" conaffinity="1" friction="1.0 0.005 0.0001" rgba="0.85 0.88 0.95 0.6" mass="0.012"/>
      <geom type="box" size="0.0025 0.0123 0.0350" pos="-0.0000 -0.0355 0.0350" quat="-0.7071 0 0 0.7071" contype="1" conaffinity="1" friction="1.0 0.005 0.0001" rgba="0.85 0.88 0.95 0.6" mass="0.012"/>
      <geom type="box" size="0.0025 0.0123 0.0350" pos="0.0178 -0.0307 0.0350" quat="-0.8660 0 0 0.5000" contype="1" conaffinity="1" friction="1.0 0.005 0.0001" rgba="0.85 0.88 0.95 0.6" mass="0.012"/>
      <geom type="box" size="0.0025 0.0123 0.0350" pos="0.0307 -0.0178 0.0350" quat="-0.9659 0 0 0.2588" contype="1" conaffinity="1" friction="1.0 0.005 0.0001" rgba="0.85 0.88 0.95 0.6" mass="0.012"/>
      <geom type="capsule" size="0.005" fromto="0 0.0355 0.0650 0 0.0355 0.1300" contype="1" conaffinity="1" friction="1.0 0.005 0.0001" rgba="0.85 0.88 0.95 0.6" mass="0.012"/>
      <geom type="capsule" size="0.005" fromto="0 -0.0355 0.0650 0 -0.0355 0.1300" contype="1" conaffinity="1" friction="1.0 0.005 0.0001" rgba="0.85 0.88 0.95 0.6" mass="0.012"/>
      <geom name="cup_bar" type="box" size="0.006 0.0405 0.012" pos="0 0 0.13" contype="1" conaffinity="1" rgba="0.5 0.5 0.55 1" mass="0.01"/>
      <site name="cup_bar" pos="0 0 0.1300" size="0.005" group="4"/>
      <site name="cup_mouth" pos="0 0 0.0700" size="0.005" group="4"/>
    </body>
    <body name="bowl" pos="0.49 0 0">
      <geom type="cylinder" size="0.058 0.003" pos="0 0 0.003" contype="1" conaffinity="1" rgba="0.6 0.35 0.25 1"/>
      <geom type="box" size="0.0030 0.0179 0.0150" pos="0.0550 0.0000 0.0150" quat="1.0000 0 0 0.0000" contype="1" conaffinity="1" rgba="0.6 0.35 0.25 1"/>
      <geom type="box" size="0.0030 0.0179 0.0150" pos="0.0476 0.0275 0.0150" quat="0.9659 0 0 0.2588" contype="1" conaffinity="1" rgba="0.6 0.35 0.25 1"/>
      <geom type="box" size="0.0030 0.0179 0.0150" pos="0.0275 0.0476 0.0150" quat="0.8660 0 0 0.5000" contype="1" conaffinity="1" rgba="0.6 0.35 0.25 1"/>
      <geom type="box" size="0.0030 0.0179 0.0150" pos="0.0000 0.0550 0.0150" quat="0.7071 0 0 0.7071" contype="1" conaffinity="1" rgba="0.6 0.35 0.25 1"/>
      <geom type="box" size="0.0030 0.0179 0.0150" pos="-0.0275 0.0476 0.0150" quat="0.5000 0 0 0.8660" contype="1" conaffinity="1" rgba="0.6 0.35 0.25 1"/>
      <geom type="box" size="0.0030 0.0179 0.0150" pos="-0.0476 0.0275 0.0150" quat="0.2588 0 0 0.9659" contype="1" conaffinity="1" rgba="0.6 0.35 0.25 1"/>
      <geom type="box" size="0.0030 0.0179 0.0150" pos="-0.0550 0.0000 0.0150" quat="0.0000 0 0 1.0000" contype="1" conaffinity="1" rgba="0.6 0.35 0.25 1"/>
      <geom type="box" size="0.0030 0.0179 0.0150" pos="-0.0476 -0.0275 0.0150" quat="-0.2588 0 0 0.9659" contype="1" conaffinity="1" rgba="0.6 0.35 0.25 1"/>
      <geom type="box" size="0.0030 0.0179 0.0150" pos="-0.0275 -0.0476 0.0150" quat="-0.5000 0 0 0.8660" contype="1" conaffinity="1" rgba="0.6 0.35 0.25 1"/>
      <geom type="box" size="0.0030 0.0179 0.0150" pos="-0.0000 -0.0550 0.0150" quat="-0.7071 0 0 0.7071" contype="1" conaffinity="1" rgba="0.6 0.35 0.25 1"/>
      <geom type="box" size="0.0030 0.0179 0.0150" pos="0.0275 -0.0476 0.0150" quat="-0.8660 0 0 0.5000" contype="1" conaffinity="1" rgba="0.6 0.35 0.25 1"/>
      <geom type="box" size="0.0030 0.0179 0.0150" pos="0.0476 -0.0275 0.0150" quat="-0.9659 0 0 0.2588" contype="1" conaffinity="1" rgba="0.6 0.35 0.25 1"/>
      <site name="bowl" pos="0 0 0.006" size="0.005" group="4"/>
    </body>
    <body name="p0" pos="0.6380 0.0000 0.0120"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p1" pos="0.6278 0.0045 0.0120"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p2" pos="0.6290 0.0156 0.0120"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p3" pos="0.6200 0.0090 0.0120"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p4" pos="0.6110 0.0156 0.0120"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p5" pos="0.6122 0.0045 0.0120"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p6" pos="0.6020 0.0000 0.0120"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p7" pos="0.6122 -0.0045 0.0120"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p8" pos="0.6110 -0.0156 0.0120"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p9" pos="0.6200 -0.0090 0.0120"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p10" pos="0.6290 -0.0156 0.0120"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p11" pos="0.6278 -0.0045 0.0120"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p12" pos="0.6374 0.0047 0.0260"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p13" pos="0.6264 0.0064 0.0260"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p14" pos="0.6247 0.0174 0.0260"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p15" pos="0.6177 0.0087 0.0260"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p16" pos="0.6073 0.0127 0.0260"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p17" pos="0.6113 0.0023 0.0260"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p18" pos="0.6026 -0.0047 0.0260"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p19" pos="0.6136 -0.0064 0.0260"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p20" pos="0.6153 -0.0174 0.0260"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p21" pos="0.6223 -0.0087 0.0260"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p22" pos="0.6327 -0.0127 0.0260"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p23" pos="0.6287 -0.0023 0.0260"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p24" pos="0.6356 0.0090 0.0400"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p25" pos="0.6245 0.0078 0.0400"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p26" pos="0.6200 0.0180 0.0400"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p27" pos="0.6155 0.0078 0.0400"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p28" pos="0.6044 0.0090 0.0400"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p29" pos="0.6110 0.0000 0.0400"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
  </worldbody>
</mujoco>
