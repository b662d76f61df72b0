<!--
  Denso VP6242 6-axis arm. Joint origins, axes and limits from SPEC §2 (the public URDF). Link masses and
  collision sizes are estimates from the vendor outline drawing (total arm mass about 13 kg); see README.md.
  Frames: base on the floor, z up; the flange frame is the `attachment_site`, z along the J6 axis.
-->
<mujoco model="vp6242">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="vp6242">
      <!-- armature: motor rotor inertia reflected through ~100:1 harmonic drives; damping: gearbox losses -->
      <!-- actfrcrange: the joint's whole actuator torque, servo and gravity compensation together, is
           clamped to the motor's range (README: the gravity compensation counts against it) -->
      <joint axis="0 0 1" armature="0.05" damping="1" frictionloss="0.1" actuatorgravcomp="true"
        actuatorfrcrange="-60 60"/>
      <!-- dampratio 1: critically damped servo; force ranges are estimates for the VP6's ~200 W class motors -->
      <position kp="4000" dampratio="1" forcerange="-60 60"/>
      <default class="vp6242_wrist">
        <joint armature="0.01" damping="0.2" frictionloss="0.05" actuatorfrcrange="-15 15"/>
        <position kp="800" dampratio="1" forcerange="-15 15"/>
      </default>
      <default class="vp6242_visual">
        <geom type="mesh" contype="0" conaffinity="0" group="2" density="0" material="vp6242_white"/>
      </default>
      <default class="vp6242_collision">
        <geom type="capsule" group="3" contype="1" conaffinity="1" condim="3"/>
      </default>
      <site group="4" size="0.005"/>
    </default>
  </default>

  <asset>
    <material name="vp6242_white" rgba="0.92 0.92 0.9 1"/>
    <material name="vp6242_grey" rgba="0.35 0.36 0.38 1"/>
    <material name="vp6242_flange" rgba="0.6 0.6 0.62 1"/>
  </asset>

  <worldbody>
    <body name="base" childclass="vp6242">
      <!-- base casting: about 0.16 m square footprint, 0.155 m to the J1 bearing -->
      <geom name="base_visual" class="vp6242_visual" type="cylinder" size="0.075 0.0775" pos="0 0 0.0775"
        material="vp6242_grey"/>
      <geom name="base_collision" class="vp6242_collision" type="cylinder" size="0.075 0.0775"
        pos="0 0 0.0775" mass="4"/>
      <body name="link1" pos="0 0 0.155" gravcomp="1">
        <joint name="joint1" range="-2.7925268 2.7925268"/>
        <!-- turret: J1 -> J2 is 0.125 m -->
        <geom name="link1_visual" class="vp6242_visual" type="cylinder" size="0.065 0.0625" pos="0 0 0.0625"/>
        <geom name="link1_collision" class="vp6242_collision" type="cylinder" size="0.065 0.0625"
          pos="0 0 0.0625" mass="2.5"/>
        <body name="link2" pos="0 0 0.125" gravcomp="1">
          <joint name="joint2" axis="0 1 0" range="-2.0943951 2.0943951"/>
          <!-- upper arm, 0.210 m between the J2 and J3 axes -->
          <geom name="link2_visual" class="vp6242_visual" type="capsule" fromto="0 0 0 0 0 0.21" size="0.05"/>
          <geom name="link2_collision" class="vp6242_collision" fromto="0 0 0 0 0 0.21" size="0.05" mass="2.2"/>
          <body name="link3" pos="0 0 0.21" gravcomp="1">
            <joint name="joint3" axis="0 1 0" range="0.33161256 2.7925268"/>
            <!-- elbow housing: the forearm axis sits 0.075 m behind J3 -->
            <geom name="link3_visual" class="vp6242_visual" type="capsule" fromto="0 0 0 -0.075 0 0" size="0.045"/>
            <geom name="link3_collision" class="vp6242_collision" fromto="0 0 0 -0.075 0 0" size="0.045"
              mass="1.5"/>
            <body name="link4" pos="-0.075 0 0" gravcomp="1">
              <joint name="joint4" range="-2.7925268 2.7925268" class="vp6242_wrist"/>
              <!-- forearm, 0.210 m from the elbow to the wrist centre; the collision capsule stops short of
                   the wrist so that J5 can fold without a false self-contact -->
              <geom name="link4_visual" class="vp6242_visual" type="capsule" fromto="0 0 0.03 0 0 0.17"
                size="0.036"/>
              <geom name="link4_collision" class="vp6242_collision" fromto="0 0 0.03 0 0 0.16" size="0.036"
                mass="1.2"/>
              <body name="link5" pos="0 0 0.21" gravcomp="1">
                <joint name="joint5" axis="0 1 0" range="-2.0943951 2.0943951" class="vp6242_wrist"/>
                <!-- wrist housing around the J5 axis -->
                <geom name="link5_visual" class="vp6242_visual" type="capsule" fromto="0 -0.035 0 0 0.035 0"
                  size="0.03"/>
                <geom name="link5_collision" class="vp6242_collision" fromto="0 -0.035 0 0 0.035 0" size="0.03"
                  mass="0.6"/>
                <!-- wrist flange housing between the J5 axis and the tool flange -->
                <geom name="link5b_visual" class="vp6242_visual" type="cylinder" fromto="0 0 0 0 0 0.062"
                  size="0.026"/>
                <!-- the same cylinder as the visual; massless: link5's 0.6 kg is on link5_collision -->
                <geom name="link5b_collision" class="vp6242_collision" type="cylinder" fromto="0 0 0 0 0 0.062"
                  size="0.026" density="0"/>
                <body name="link6" pos="0 0 0.07" gravcomp="1">
                  <joint name="joint6" range="-6.2831853 6.2831853" class="vp6242_wrist"/>
                  <!-- tool flange, ISO 9409-1-31.5 class: 0.04 m diameter -->
                  <geom name="link6_visual" class="vp6242_visual" type="cylinder" size="0.02 0.004"
                    pos="0 0 -0.004" material="vp6242_flange"/>
                  <geom name="link6_collision" class="vp6242_collision" type="cylinder" size="0.02 0.004"
                    pos="0 0 -0.012" mass="0.1"/>
                  <site name="attachment_site"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <contact>
    <!-- adjacent links touch at their shared joints by construction -->
    <exclude body1="base" body2="link1"/>
    <exclude body1="link1" body2="link2"/>
    <exclude body1="link2" body2="link3"/>
    <exclude body1="link3" body2="link4"/>
    <!-- the elbow housing keeps the forearm off the upper arm over the whole J3 range (19°..160°) -->
    <exclude body1="link2" body2="link4"/>
    <exclude body1="link4" body2="link5"/>
    <exclude body1="link5" body2="link6"/>
    <exclude body1="link4" body2="link6"/>
  </contact>

  <actuator>
    <position name="actuator1" joint="joint1" class="vp6242" ctrlrange="-2.7925268 2.7925268"/>
    <position name="actuator2" joint="joint2" class="vp6242" ctrlrange="-2.0943951 2.0943951"/>
    <position name="actuator3" joint="joint3" class="vp6242" ctrlrange="0.33161256 2.7925268"/>
    <position name="actuator4" joint="joint4" class="vp6242_wrist" ctrlrange="-2.7925268 2.7925268"/>
    <position name="actuator5" joint="joint5" class="vp6242_wrist" ctrlrange="-2.0943951 2.0943951"/>
    <position name="actuator6" joint="joint6" class="vp6242_wrist" ctrlrange="-6.2831853 6.2831853"/>
  </actuator>

  <keyframe>
    <!-- home: elbow 90°, wrist 90°: flange pointing down 0.21 m in front of the base, inside all limits -->
    <key name="home" qpos="0 0 1.5707963 0 1.5707963 0" ctrl="0 0 1.5707963 0 1.5707963 0"/>
  </keyframe>
</mujoco>
