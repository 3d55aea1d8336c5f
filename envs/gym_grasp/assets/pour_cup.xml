<!-- PourCup: a cup full of 30 particles (spheres that collide with the cup, bowl and table but
     not with each other or the hand, which keeps contacts few) and an empty bowl. The cup has a rigid
     flat bar handle (a plate, so it cannot turn in the hooked fingers) across its top (along y), which this hand can hook like the drawer's bar; pouring
     rolls the hand about the world x axis. Generated geometry: 12 wall segments per container. -->
<mujoco model="pour_cup">
  <include file="common.xml"/>
  <include file="robot.xml"/>
  <worldbody>
    <body name="cup" pos="0.55 0.06 0">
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
    <body name="bowl" pos="0.55 -0.12 0">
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
    <body name="p0" pos="0.5680 0.0600 0.0120"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p1" pos="0.5578 0.0645 0.0120"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p2" pos="0.5590 0.0756 0.0120"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p3" pos="0.5500 0.0690 0.0120"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p4" pos="0.5410 0.0756 0.0120"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p5" pos="0.5422 0.0645 0.0120"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p6" pos="0.5320 0.0600 0.0120"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p7" pos="0.5422 0.0555 0.0120"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p8" pos="0.5410 0.0444 0.0120"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p9" pos="0.5500 0.0510 0.0120"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p10" pos="0.5590 0.0444 0.0120"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p11" pos="0.5578 0.0555 0.0120"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p12" pos="0.5674 0.0647 0.0260"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p13" pos="0.5564 0.0664 0.0260"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p14" pos="0.5547 0.0774 0.0260"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p15" pos="0.5477 0.0687 0.0260"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p16" pos="0.5373 0.0727 0.0260"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p17" pos="0.5413 0.0623 0.0260"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p18" pos="0.5326 0.0553 0.0260"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p19" pos="0.5436 0.0536 0.0260"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p20" pos="0.5453 0.0426 0.0260"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p21" pos="0.5523 0.0513 0.0260"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p22" pos="0.5627 0.0473 0.0260"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p23" pos="0.5587 0.0577 0.0260"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p24" pos="0.5656 0.0690 0.0400"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p25" pos="0.5545 0.0678 0.0400"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p26" pos="0.5500 0.0780 0.0400"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p27" pos="0.5455 0.0678 0.0400"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p28" pos="0.5344 0.0690 0.0400"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
    <body name="p29" pos="0.5410 0.0600 0.0400"><freejoint/><geom type="sphere" size="0.0065" mass="0.002" contype="2" conaffinity="1" condim="1" rgba="0.2 0.45 0.95 1"/></body>
  </worldbody>
</mujoco>
