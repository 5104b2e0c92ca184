<!--
  Barrett Hand BH8-262, robot-only MJCF (numbers and sources in README.md beside this file).

  Hand frame (project contract): site "palm" at the palm centre, +z = approach direction (out of
  the palm), +x from finger 3 toward the fingers 1/2 side.

  Fingers 1 and 2 sit on spread knuckles whose axes are 25 mm either side of the palm centre
  (Aw); the knuckle arm (A1 = 50 mm) carries the inner joint. Finger 3 has a fixed knuckle on the
  other side. Each finger: inner link (A2 = 70 mm) and outer link (A3 = 50 mm) with the outer
  link bent inward by a fixed 42 deg (Phi3). Joint zero of the inner joint is the finger splayed
  35 deg outward (open aperture ~17 cm; see README.md for why).
  Knuckle frames have x pointing radially outward; every finger closes toward its local -x.

  The TorqueSwitch (one motor per finger, clutch, breakaway, stall) is a controller-level state
  machine in shapegrasp_env/sim/hand.py over the joint servos defined here: inner and outer
  servos are driven with the coupling ratio while the clutch holds; the inner servo target is
  frozen (worm drive, not backdrivable) once its torque, set by the contacts, passes the
  breakaway torque. Servo force limits are the stall torques.
-->
<mujoco model="barrett_bh8_262">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="bh8">
      <joint type="hinge" axis="0 -1 0" damping="0.02" armature="0.001"/>
      <default class="bh8_visual">
        <geom contype="0" conaffinity="0" group="2" density="0" rgba="0.75 0.77 0.80 1"/>
      </default>
      <!-- contype 2 / conaffinity 0: the hand touches the environment (conaffinity 3) through
           dynamic contacts and objects only through explicit pairs made by scene.py (whose
           friction combines the hand material's and the object's); never itself or the arm -->
      <default class="bh8_collision">
        <!-- friction 0.3: aluminium against the (laminate) table; MuJoCo uses the larger of
             the two geoms' values. Against objects the pair friction applies (scene.py). -->
        <geom contype="2" conaffinity="0" group="3" density="0" condim="3" material="bh8_aluminium"
              friction="0.3 0.005 0.0001"/>
      </default>
      <!-- finger servos: the motor position is the actuator's activation, integrated from the
           commanded speed (ctrl, rad/s) every physics step so the target moves smoothly between
           control updates; force = kp (act - q) - kv qdot, clamped to the motor's torque.
           actrange: the inner motor may run 12 deg past the joint range (the limit then
           blocks the link like a contact, and the clutch breaks away on it) -->
      <default class="bh8_inner">
        <!-- forcerange: load the worm drive holds once the clutch has broken away (2 kg per
             finger at ~0.1 m, Barrett load limit) -->
        <general dyntype="integrator" gaintype="fixed" biastype="affine" gainprm="20"
                 biasprm="0 -20 -0.3" actearly="true" actlimited="true" actrange="0 2.65"
                 ctrlrange="-5 5" forcerange="-2.0 2.0"/>
      </default>
      <default class="bh8_outer">
        <!-- forcerange = outer stall torque: ~20 N at the fingertip, ~45 mm from the joint
             (BH8-262 manual, stalled fingertip force) -->
        <general dyntype="integrator" gaintype="fixed" biastype="affine" gainprm="20"
                 biasprm="0 -20 -0.3" actearly="true" actlimited="true" actrange="0 0.85"
                 ctrlrange="-5 5" forcerange="-0.9 0.9"/>
      </default>
    </default>
  </default>

  <asset>
    <!-- anodised aluminium cover: friction 0.5 is the hand side of the contact; scene.py
         combines it with the object's by the geometric mean -->
    <material name="bh8_aluminium" rgba="0.72 0.74 0.78 1" specular="0.6" shininess="0.6"/>
  </asset>

  <worldbody>
    <body name="bh8_palm" childclass="bh8">
      <!-- palm 0.506 kg + finger 3 fixed knuckle 0.141 kg (jhu-lcsr barrett_model URDF) -->
      <inertial pos="0 0 0.045" mass="0.647" diaginertia="0.0011 0.0011 0.0008"/>
      <!-- wrist/palm body: cylinder r 0.045 (jhu-lcsr URDF), 80 mm from flange to palm face -->
      <geom class="bh8_visual" type="cylinder" size="0.045 0.036" pos="0 0 0.036"/>
      <geom class="bh8_visual" type="box" size="0.05 0.045 0.004" pos="0 0 0.076"/>
      <geom name="bh8_palm_body" class="bh8_collision" type="cylinder" size="0.045 0.036" pos="0 0 0.036"/>
      <geom name="bh8_palm_plate" class="bh8_collision" type="box" size="0.05 0.045 0.004" pos="0 0 0.076"/>
      <site name="palm" pos="0 0 0.08" size="0.006" rgba="1 0 0 1" group="4"/>
      <!-- depth sensor (the paper's Xtion on the wrist, Fig. 1) on a bracket 0.13 m to the -y
           side of the palm centre, 1 cm behind the palm face, looking along +z: the open
           fingers stay outside its 58 x 45 deg view. MuJoCo cameras look along their -z with
           y up: quat (0 1 0 0) = 180 deg about x maps camera -z to hand +z. -->
      <geom class="bh8_visual" type="box" size="0.018 0.045 0.006" pos="0 -0.085 0.064" rgba="0.1 0.1 0.1 1"/>
      <geom class="bh8_visual" type="box" size="0.09 0.015 0.012" pos="0 -0.13 0.058" rgba="0.1 0.1 0.1 1"/>
      <camera name="wrist_depth" pos="0 -0.13 0.07" quat="0 1 0 0" fovy="45"/>

      <!-- finger 1: spread knuckle at +y (Aw = 25 mm), spreading outward about +z -->
      <body name="f1_knuckle" pos="0 0.025 0.08">
        <inertial pos="0.025 0 0.01" mass="0.141" diaginertia="0.00003 0.00007 0.00007"/>
        <joint name="f1_spread" axis="0 0 1" range="0 3.1416" damping="0.1" armature="0.005"/>
        <geom class="bh8_visual" type="box" size="0.03 0.012 0.008" pos="0.025 0 0.009"/>
        <geom name="f1_knuckle_geom" class="bh8_collision" type="box" size="0.03 0.012 0.008" pos="0.025 0 0.009"/>
        <body name="f1_inner" pos="0.05 0 0.012" quat="0.953717 0 0.300706 0">
          <inertial pos="0 0 0.035" mass="0.062" diaginertia="0.000028 0.000028 0.000005"/>
          <joint name="f1_inner" range="0 2.4435"/>
          <geom class="bh8_visual" type="capsule" size="0.012" fromto="0 0 0 0 0 0.07"/>
          <geom name="f1_inner_geom" class="bh8_collision" type="capsule" size="0.012" fromto="0 0 0.006 0 0 0.07"/>
          <body name="f1_outer" pos="0 0 0.07" quat="0.933580 0 -0.358368 0">
            <inertial pos="0 0 0.022" mass="0.041" diaginertia="0.000009 0.000009 0.000002"/>
            <joint name="f1_outer" range="0 0.8378"/>
            <geom class="bh8_visual" type="capsule" size="0.010" fromto="0 0 0 0 0 0.045"/>
            <geom name="f1_outer_geom" class="bh8_collision" type="capsule" size="0.010" fromto="0 0 0.006 0 0 0.045"/>
            <site name="f1_tip" pos="0 0 0.055" size="0.004" group="4"/>
          </body>
        </body>
      </body>

      <!-- finger 2: mirror of finger 1 at -y, spreading outward about -z -->
      <body name="f2_knuckle" pos="0 -0.025 0.08">
        <inertial pos="0.025 0 0.01" mass="0.141" diaginertia="0.00003 0.00007 0.00007"/>
        <joint name="f2_spread" axis="0 0 -1" range="0 3.1416" damping="0.1" armature="0.005"/>
        <geom class="bh8_visual" type="box" size="0.03 0.012 0.008" pos="0.025 0 0.009"/>
        <geom name="f2_knuckle_geom" class="bh8_collision" type="box" size="0.03 0.012 0.008" pos="0.025 0 0.009"/>
        <body name="f2_inner" pos="0.05 0 0.012" quat="0.953717 0 0.300706 0">
          <inertial pos="0 0 0.035" mass="0.062" diaginertia="0.000028 0.000028 0.000005"/>
          <joint name="f2_inner" range="0 2.4435"/>
          <geom class="bh8_visual" type="capsule" size="0.012" fromto="0 0 0 0 0 0.07"/>
          <geom name="f2_inner_geom" class="bh8_collision" type="capsule" size="0.012" fromto="0 0 0.006 0 0 0.07"/>
          <body name="f2_outer" pos="0 0 0.07" quat="0.933580 0 -0.358368 0">
            <inertial pos="0 0 0.022" mass="0.041" diaginertia="0.000009 0.000009 0.000002"/>
            <joint name="f2_outer" range="0 0.8378"/>
            <geom class="bh8_visual" type="capsule" size="0.010" fromto="0 0 0 0 0 0.045"/>
            <geom name="f2_outer_geom" class="bh8_collision" type="capsule" size="0.010" fromto="0 0 0.006 0 0 0.045"/>
            <site name="f2_tip" pos="0 0 0.055" size="0.004" group="4"/>
          </body>
        </body>
      </body>

      <!-- finger 3 (thumb): fixed knuckle on the -x side; its frame is turned 180 deg about z so
           that its local x points outward (-x of the hand) like the other knuckles -->
      <body name="f3_knuckle" pos="0 0 0.08" quat="0 0 0 1">
        <geom class="bh8_visual" type="box" size="0.012 0.012 0.008" pos="0.045 0 0.009"/>
        <geom name="f3_knuckle_geom" class="bh8_collision" type="box" size="0.012 0.012 0.008" pos="0.045 0 0.009"/>
        <body name="f3_inner" pos="0.05 0 0.012" quat="0.953717 0 0.300706 0">
          <inertial pos="0 0 0.035" mass="0.062" diaginertia="0.000028 0.000028 0.000005"/>
          <joint name="f3_inner" range="0 2.4435"/>
          <geom class="bh8_visual" type="capsule" size="0.012" fromto="0 0 0 0 0 0.07"/>
          <geom name="f3_inner_geom" class="bh8_collision" type="capsule" size="0.012" fromto="0 0 0.006 0 0 0.07"/>
          <body name="f3_outer" pos="0 0 0.07" quat="0.933580 0 -0.358368 0">
            <inertial pos="0 0 0.022" mass="0.041" diaginertia="0.000009 0.000009 0.000002"/>
            <joint name="f3_outer" range="0 0.8378"/>
            <geom class="bh8_visual" type="capsule" size="0.010" fromto="0 0 0 0 0 0.045"/>
            <geom name="f3_outer_geom" class="bh8_collision" type="capsule" size="0.010" fromto="0 0 0.006 0 0 0.045"/>
            <site name="f3_tip" pos="0 0 0.055" size="0.004" group="4"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <equality>
    <!-- fingers 1 and 2 spread symmetrically (one spread motor, Barrett) -->
    <joint name="spread_coupling" joint1="f2_spread" joint2="f1_spread" polycoef="0 1 0 0 0"/>
  </equality>

  <actuator>
    <!-- spread: worm-driven position servo, 0-180 deg -->
    <general name="spread" class="bh8" joint="f1_spread" gaintype="fixed" biastype="affine"
             gainprm="10" biasprm="0 -10 -1" forcerange="-3 3" ctrlrange="0 3.1416"/>
    <general name="f1_inner" class="bh8_inner" joint="f1_inner"/>
    <general name="f1_outer" class="bh8_outer" joint="f1_outer"/>
    <general name="f2_inner" class="bh8_inner" joint="f2_inner"/>
    <general name="f2_outer" class="bh8_outer" joint="f2_outer"/>
    <general name="f3_inner" class="bh8_inner" joint="f3_inner"/>
    <general name="f3_outer" class="bh8_outer" joint="f3_outer"/>
  </actuator>
</mujoco>
