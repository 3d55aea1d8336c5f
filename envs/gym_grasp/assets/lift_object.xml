<!-- LiftObject: a lemon-sized ellipsoid (7 x 5.6 x 4.8 cm, 120 g; the short vertical axis keeps it from rolling away) dropped at a random position on
     the table (the env places and settles it at reset). -->
<mujoco model="lift_object">
  <include file="common.xml"/>
  <include file="robot.xml"/>
  <worldbody>
    <body name="lemon" pos="0.56 0 0.03">
      <freejoint name="lemon_free"/>
      <!-- rolling resistance: a bare ellipsoid would keep rocking on the table for seconds -->
      <geom name="lemon" type="ellipsoid" size="0.035 0.028 0.024" mass="0.12" rgba="0.95 0.85 0.15 1"
            friction="1.0 0.005 0.005" condim="6" contype="1" conaffinity="1"/>
    </body>
  </worldbody>
</mujoco>
