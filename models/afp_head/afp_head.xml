<!--
  Fibre placement head for the Denso flange: a bracket, the head housing and the compaction roller.
  Frame: `head` is the flange frame (z out of the flange). The `tool` site is the roller contact line with
  SPEC §4's convention: z_tool along the compaction force (into the surface), x_tool along the course,
  y_tool the roller axis. The roller width equals the course width; `cell.workcell` resizes it per scenario.
-->
<mujoco model="afp_head">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="head">
      <default class="head_visual">
        <geom contype="0" conaffinity="0" group="2" density="0"/>
      </default>
      <default class="head_collision">
        <geom group="3" contype="1" conaffinity="1"/>
      </default>
      <site group="4" size="0.003"/>
    </default>
  </default>

  <asset>
    <material name="head_blue" rgba="0.15 0.35 0.7 1"/>
    <material name="roller_rubber" rgba="0.25 0.25 0.25 1"/>
  </asset>

  <worldbody>
    <body name="head" childclass="head">
      <!-- adapter plate on the ISO flange, 0.05 m diameter, 0.01 m thick -->
      <geom name="adapter_visual" class="head_visual" type="cylinder" size="0.025 0.005" pos="0 0 0.005"
        material="head_blue"/>
      <!-- housing with the tow feed and cutter: 0.06 x 0.05 x 0.08 m -->
      <geom name="housing_visual" class="head_visual" type="box" size="0.03 0.025 0.04" pos="0 0 0.05"
        material="head_blue"/>
      <geom name="housing_collision" class="head_collision" type="box" size="0.03 0.025 0.04" pos="0 0 0.05"
        mass="1.0"/>
      <!-- fork holding the roller: two cheeks either side of it -->
      <geom name="fork_visual" class="head_visual" type="box" size="0.012 0.022 0.015" pos="0 0 0.105"
        material="head_blue"/>
      <geom name="fork_collision" class="head_collision" type="box" size="0.012 0.022 0.015" pos="0 0 0.105"
        mass="0.2"/>
      <!-- compaction roller: radius 0.015 m, axis along y; half-width = course width / 2 (default 4 x 6.35 mm) -->
      <geom name="roller_visual" class="head_visual" type="cylinder" size="0.015 0.0127" pos="0 0 0.135"
        euler="1.5707963 0 0" material="roller_rubber"/>
      <geom name="roller_collision" class="head_collision" type="cylinder" size="0.015 0.0127" pos="0 0 0.135"
        euler="1.5707963 0 0" mass="0.1"/>
      <!-- roller contact line: 0.135 m + roller radius 0.015 m from the flange -->
      <site name="tool" pos="0 0 0.15"/>
    </body>
  </worldbody>
</mujoco>
