<!--
  Rotary stage (Aerotech AGR75 class) with a three-jaw chuck. The stage spins the mandrel about the platform
  normal; dimensions are those of the AGR75 outline class (see README.md). Frame: `stage_base` sits on the
  platform top face, z along the platform normal. The mandrel attaches at the `chuck_face` site.
-->
<mujoco model="rotary_stage">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="stage">
      <joint axis="0 0 1" armature="0.002" damping="0.05"/>
      <!-- direct-drive torque motor: stiff position loop (encoder-based), critically damped -->
      <position kp="200" dampratio="1" forcerange="-10 10"/>
      <default class="stage_visual">
        <geom contype="0" conaffinity="0" group="2" density="0"/>
      </default>
      <default class="stage_collision">
        <geom group="3" contype="1" conaffinity="1"/>
      </default>
      <site group="4" size="0.004"/>
    </default>
  </default>

  <asset>
    <material name="stage_black" rgba="0.12 0.12 0.13 1"/>
    <material name="stage_table" rgba="0.55 0.56 0.6 1"/>
    <material name="chuck_steel" rgba="0.7 0.7 0.72 1"/>
  </asset>

  <worldbody>
    <body name="stage_base" childclass="stage">
      <!-- housing: 0.135 m square, 0.058 m tall (AGR75 outline class) -->
      <geom name="housing_visual" class="stage_visual" type="box" size="0.0675 0.0675 0.029" pos="0 0 0.029"
        material="stage_black"/>
      <geom name="housing_collision" class="stage_collision" type="box" size="0.0675 0.0675 0.029"
        pos="0 0 0.029" mass="2.2"/>
      <body name="stage_table" pos="0 0 0.058">
        <!-- continuous rotation: no joint range; the actuator takes any angle -->
        <joint name="stage" type="hinge" limited="false"/>
        <!-- rotating table, 0.11 m diameter, 0.008 m proud of the housing -->
        <geom name="table_visual" class="stage_visual" type="cylinder" size="0.055 0.004" pos="0 0 0.004"
          material="stage_table"/>
        <geom name="table_collision" class="stage_collision" type="cylinder" size="0.055 0.004" pos="0 0 0.004"
          mass="0.4"/>
        <!-- three-jaw chuck: 0.08 m body, 0.03 m tall, jaws 0.015 m tall at 120 degrees -->
        <geom name="chuck_visual" class="stage_visual" type="cylinder" size="0.04 0.015" pos="0 0 0.023"
          material="chuck_steel"/>
        <geom name="chuck_collision" class="stage_collision" type="cylinder" size="0.04 0.015" pos="0 0 0.023"
          mass="0.8"/>
        <geom name="jaw1_visual" class="stage_visual" type="box" size="0.012 0.006 0.0075" pos="0.022 0 0.0455"
          material="chuck_steel"/>
        <geom name="jaw2_visual" class="stage_visual" type="box" size="0.012 0.006 0.0075"
          pos="-0.011 0.019053 0.0455" euler="0 0 2.0943951" material="chuck_steel"/>
        <geom name="jaw3_visual" class="stage_visual" type="box" size="0.012 0.006 0.0075"
          pos="-0.011 -0.019053 0.0455" euler="0 0 -2.0943951" material="chuck_steel"/>
        <geom name="jaws_collision" class="stage_collision" type="cylinder" size="0.034 0.0075" pos="0 0 0.0455"
          mass="0.1"/>
        <!-- the mandrel's mounting face sits on the jaw tops, 0.053 m above the table joint -->
        <site name="chuck_face" pos="0 0 0.053"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position name="stage" joint="stage" class="stage" ctrllimited="false"/>
  </actuator>

  <keyframe>
    <key name="home" qpos="0" ctrl="0"/>
  </keyframe>
</mujoco>
