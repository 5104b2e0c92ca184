<!--
  Unimation PUMA 560, robot-only MJCF, written from the standard DH table of Corke's Robotics
  Toolbox (models/DH/Puma560.py; numbers and sources in README.md beside this file).

  Body layout: each body link<i> sits in DH frame {i-1}; its hinge turns about the local z axis
  (joint i); the next body is placed at Tz(d_i) Tx(a_i) Rx(alpha_i). Masses, centres of mass and
  inertias are Corke's (given in DH frame {i}), re-expressed in these body frames.
  Collision: the arm links (class puma_collision) collide with the environment and objects but
  not with each other nor with the hand (contype/conaffinity, see README).
  The flange site is where a tool is attached (MjSpec.attach in shapegrasp_env/sim/scene.py).
-->
<mujoco model="puma560">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="puma560">
      <!-- armature = motor inertia Jm * gear^2, damping = motor viscous friction B * gear^2
           (Corke's Puma560 Jm, B, G; see README). Per joint values set below. -->
      <joint type="hinge" axis="0 0 1"/>
      <!-- joint torque motors; ranges ~ peak joint torques (README, approximate) -->
      <motor ctrllimited="true"/>
      <default class="puma_visual">
        <geom type="capsule" contype="0" conaffinity="0" group="2" density="0" rgba="0.82 0.82 0.78 1"/>
      </default>
      <default class="puma_collision">
        <!-- contype 4 / conaffinity 1: hits the environment (conaffinity 3) and objects (contype 1),
             never another robot geom -->
        <geom type="capsule" contype="4" conaffinity="1" group="3" density="0" condim="3"
              friction="0.5 0.005 0.0001"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="puma_base" childclass="puma560">
      <!-- static pedestal up to the shoulder housing -->
      <geom class="puma_visual" type="cylinder" size="0.09 0.26" pos="0 0 0.26"/>
      <geom class="puma_collision" type="cylinder" size="0.09 0.26" pos="0 0 0.26"/>
      <body name="link1">
        <!-- Corke: m1 = 0, I1yy = 0.35 (about the vertical axis here). Only the inertia about
             joint 1 matters; the other two moments are set to half of it (triangle inequality),
             the mass to 1 g because MuJoCo needs a positive one. -->
        <inertial pos="0 0 0.672" mass="0.001" diaginertia="0.175 0.175 0.35"/>
        <joint name="joint1" range="-2.7925 2.7925" armature="0.7840" damping="5.80"/>
        <geom class="puma_visual" type="cylinder" size="0.09 0.08" pos="0 0 0.59"/>
        <geom class="puma_visual" size="0.08" fromto="0 0 0.672 0 0 0.80"/>
        <geom class="puma_collision" size="0.08" fromto="0 0 0.55 0 0 0.80"/>
        <!-- d1 = 0.672, a1 = 0, alpha1 = pi/2 -->
        <body name="link2" pos="0 0 0.672" quat="0.707107 0.707107 0 0">
          <inertial pos="0.068 0.006 0.2275" mass="17.4" diaginertia="0.13 0.524 0.539"/>
          <joint name="joint2" range="-0.7854 3.9270" armature="2.3248" damping="9.50"/>
          <geom class="puma_visual" size="0.085" fromto="0 0 0.13 0 0 0.27"/>
          <geom class="puma_visual" size="0.065" fromto="0 0 0.24 0.4318 0 0.24"/>
          <geom class="puma_collision" size="0.065" fromto="0 0 0.24 0.4318 0 0.24"/>
          <!-- d2 = 0, a2 = 0.4318, alpha2 = 0 -->
          <body name="link3" pos="0.4318 0 0">
            <!-- Corke: I3 = (0.066, 0.086, 0.0125) in frame {3}; 0.0125 raised to 0.020 to satisfy the
                 triangle inequality MuJoCo enforces -->
            <inertial pos="0 0.07 0.16415" mass="4.8" diaginertia="0.066 0.020 0.086"/>
            <joint name="joint3" range="-3.9270 0.7854" armature="0.5769" damping="3.98"/>
            <geom class="puma_visual" size="0.06" fromto="0 0 0.13 0 0 0.24"/>
            <geom class="puma_visual" size="0.045" fromto="0.0203 -0.04 0.15005 0.0203 0.33 0.15005"/>
            <geom class="puma_collision" size="0.045" fromto="0.0203 -0.04 0.15005 0.0203 0.33 0.15005"/>
            <!-- d3 = 0.15005, a3 = 0.0203, alpha3 = -pi/2 -->
            <body name="link4" pos="0.0203 0 0.15005" quat="0.707107 -0.707107 0 0">
              <inertial pos="0 0 0.4508" mass="0.82" diaginertia="0.0018 0.0018 0.0013"/>
              <joint name="joint4" range="-1.9199 2.9671" armature="0.1908" damping="0.412"/>
              <geom class="puma_visual" size="0.038" fromto="0 0 0.33 0 0 0.40"/>
              <geom class="puma_collision" size="0.038" fromto="0 0 0.33 0 0 0.40"/>
              <!-- d4 = 0.4318, a4 = 0, alpha4 = pi/2 -->
              <body name="link5" pos="0 0 0.4318" quat="0.707107 0.707107 0 0">
                <inertial pos="0 0 0" mass="0.34" diaginertia="0.0003 0.0003 0.0004"/>
                <joint name="joint5" range="-1.7453 1.7453" armature="0.1707" damping="0.427"/>
                <geom class="puma_visual" size="0.035" fromto="0 0 -0.035 0 0 0.035"/>
                <geom class="puma_collision" size="0.035" fromto="0 0 -0.035 0 0 0.035"/>
                <!-- d5 = 0, a5 = 0, alpha5 = -pi/2 -->
                <body name="link6" quat="0.707107 -0.707107 0 0">
                  <inertial pos="0 0 0.032" mass="0.09" diaginertia="0.00015 0.00015 0.00004"/>
                  <joint name="joint6" range="-4.6426 4.6426" armature="0.1941" damping="0.216"/>
                  <geom class="puma_visual" type="cylinder" size="0.03 0.0281" pos="0 0 0.0281"/>
                  <!-- flange 56.25 mm beyond the wrist centre (d6 of Corke's puma560akb) -->
                  <site name="flange" pos="0 0 0.05625" size="0.01" group="4"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="joint1" joint="joint1" class="puma560" ctrlrange="-97.6 97.6"/>
    <motor name="joint2" joint="joint2" class="puma560" ctrlrange="-186.4 186.4"/>
    <motor name="joint3" joint="joint3" class="puma560" ctrlrange="-89.4 89.4"/>
    <motor name="joint4" joint="joint4" class="puma560" ctrlrange="-24.2 24.2"/>
    <motor name="joint5" joint="joint5" class="puma560" ctrlrange="-20.1 20.1"/>
    <motor name="joint6" joint="joint6" class="puma560" ctrlrange="-21.3 21.3"/>
  </actuator>

  <keyframe>
    <!-- Corke's "qn" nominal pose rotated so the wrist points down in front of the robot -->
    <key name="home" qpos="0 0.7854 3.1416 0 0.7854 0"/>
  </keyframe>
</mujoco>
