<!--
  Scene "tripod" (the paper's experiment A): the PUMA 560 at the world origin and a thin post in
  front of it whose small sticky top (an adhesion actuator) holds the object quasi-statically;
  nothing else is near the object for the fingers to use. The hand and the object are attached
  by shapegrasp_env/sim/scene.py. TRIPOD_TOP_Z / OBJECT_SITE_XY in scene.py mirror this file.
-->
<mujoco model="shapegrasp_tripod">
  <include file="../puma560/puma560.xml"/>

  <!-- the table scene's options (table.xml says why) -->
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="100">
    <flag autoreset="disable"/>
  </option>

  <visual>
    <global offwidth="1280" offheight="960"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5"/>
  </visual>

  <default>
    <default class="environment">
      <geom contype="1" conaffinity="3" condim="3" friction="0.6 0.005 0.0001" group="0"/>
    </default>
  </default>

  <asset>
    <texture name="floor" type="2d" builtin="checker" rgb1="0.55 0.55 0.55" rgb2="0.45 0.45 0.45" width="256" height="256"/>
    <material name="floor" texture="floor" texrepeat="6 6"/>
    <material name="post" rgba="0.2 0.2 0.22 1"/>
  </asset>

  <worldbody>
    <light name="top" pos="0.5 0 2.5" dir="0 0 -1" directional="true"/>
    <geom name="floor" class="environment" type="plane" size="3 3 0.05" material="floor"/>
    <!-- post 8 mm radius, top 0.50 m high (TRIPOD_TOP_Z) at the object site (0.62, 0.15) -->
    <body name="tripod" pos="0.62 0.15 0">
      <geom name="tripod_post" class="environment" type="cylinder" size="0.008 0.235" pos="0 0 0.235" material="post"/>
      <geom class="environment" type="cylinder" size="0.12 0.01" pos="0 0 0.01" material="post"/>
    </body>
    <!-- sticky top: a separate static body so the adhesion actuator acts on its contacts only -->
    <body name="tripod_top" pos="0.62 0.15 0.49">
      <geom name="tripod_pad" class="environment" type="cylinder" size="0.02 0.005" pos="0 0 0.005"
            friction="1.0 0.005 0.0001" margin="0.002" gap="0.002" rgba="0.9 0.3 0.3 1"/>
    </body>
    <camera name="overview" pos="1.6 -1.2 1.3" xyaxes="0.6 0.8 0 -0.35 0.26 0.9" fovy="45"/>
  </worldbody>

  <actuator>
    <!-- holds the object like the paper's sticky tripod; the 30 cm lift pulls it off.
         gain: pull in N at ctrl 1, shared among the pad's contacts -->
    <adhesion name="tripod_adhesion" body="tripod_top" ctrlrange="0 1" gain="4"/>
  </actuator>
</mujoco>
