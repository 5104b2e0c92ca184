<!--
  Scene "clutter": the table scene (several objects are placed on it by scene.py); the PUMA 560 on the floor at the world origin, a table in front of it (+x).
  The Barrett hand is attached at the arm's "flange" site by shapegrasp_env/sim/scene.py
  (MjSpec.attach; MJCF cannot attach into a body that comes from an include). Objects are
  attached there too. Numbers that code relies on (table top height, object site) are mirrored
  in scene.py as TABLE_TOP_Z / OBJECT_SITE_XY and checked against this file by tests.
-->
<mujoco model="shapegrasp_clutter">
  <include file="../puma560/puma560.xml"/>

  <!-- 2 ms step, implicitfast (stiff finger servos, joint damping), elliptic friction cones and
       impratio 100 (MuJoCo Menagerie's value) against creeping slip: at 10 a lying cylinder
       crept 10-13 mm out of a static grasp in the 10 s hold (1-2 mm at 100; docs/robot.md);
       autoreset off so physics.py sees blow-ups -->
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="100">
    <flag autoreset="disable"/>
  </option>

  <visual>
    <global offwidth="1280" offheight="960"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5"/>
  </visual>

  <default>
    <!-- environment: contype 1 / conaffinity 3 collides with objects, the arm and the hand -->
    <default class="environment">
      <geom contype="1" conaffinity="3" condim="3" friction="0.6 0.005 0.0001" group="0"/>
    </default>
  </default>

  <asset>
    <texture name="floor" type="2d" builtin="checker" rgb1="0.55 0.55 0.55" rgb2="0.45 0.45 0.45" width="256" height="256"/>
    <material name="floor" texture="floor" texrepeat="6 6"/>
    <material name="wood" rgba="0.62 0.47 0.33 1"/>
  </asset>

  <worldbody>
    <light name="top" pos="0.5 0 2.5" dir="0 0 -1" directional="true"/>
    <geom name="floor" class="environment" type="plane" size="3 3 0.05" material="floor"/>
    <!-- table top 0.40 m high (TABLE_TOP_Z), 0.6 x 0.8 m, its near edge 0.25 m from the base -->
    <body name="table" pos="0.55 0 0">
      <!-- friction 0.3: laminate top (the hand's fingertips slide on it) -->
      <geom name="table_top" class="environment" type="box" size="0.30 0.40 0.02" pos="0 0 0.38"
            material="wood" friction="0.3 0.005 0.0001"/>
      <geom class="environment" type="box" size="0.02 0.02 0.18" pos="0.26 0.36 0.18" contype="0" conaffinity="0" material="wood"/>
      <geom class="environment" type="box" size="0.02 0.02 0.18" pos="0.26 -0.36 0.18" contype="0" conaffinity="0" material="wood"/>
      <geom class="environment" type="box" size="0.02 0.02 0.18" pos="-0.26 0.36 0.18" contype="0" conaffinity="0" material="wood"/>
      <geom class="environment" type="box" size="0.02 0.02 0.18" pos="-0.26 -0.36 0.18" contype="0" conaffinity="0" material="wood"/>
    </body>
    <camera name="overview" pos="1.6 -1.2 1.3" xyaxes="0.6 0.8 0 -0.35 0.26 0.9" fovy="45"/>
  </worldbody>
</mujoco>
