<!--
  The 3-D passive cobotic manipulator (SPEC §9; the seed cobot-3dp-matlab-and-papers.txt).
  A hollow sphere on a ball joint, held by three steered wheels; a two-link arm on top, its first link
  carried by the sphere's roll and pitch and held against yaw by a two-axis holding joint (the paper's
  concentric multilink spherical joint); the elbow driven by the sphere's yaw through a cable, 2 turns of
  yaw per elbow turn. Only the steering hinges are actuated: the device is passive.
  Units SI. Frame `base`: origin at the sphere centre, z up, the FK frame of cell/cobot3dp.py.
  Every number and where it comes from: README.md.
-->
<mujoco model="cobot3dp">
  <compiler angle="radian" autolimits="true"/>

  <!-- Small step for the stiff no-slip contacts; elliptic cones, a high impratio and the noslip solver
       keep the wheels from creeping sideways (README: "Contacts"). -->
  <option timestep="0.0005" integrator="implicitfast" cone="elliptic" impratio="10" noslip_iterations="10"/>

  <default>
    <default class="cobot3dp">
      <geom type="sphere" contype="0" conaffinity="0" group="2" density="0"/>
      <site group="4" size="0.005"/>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2"/>
      </default>
      <default class="collision">
        <geom group="3" condim="3" friction="1.5 0.005 0.0001" solref="0.002 1" solimp="0.95 0.99 0.001"/>
        <!-- Only wheel-sphere pairs collide: the sphere has contype 2, a wheel conaffinity 2. -->
        <default class="sphere_shell">
          <geom contype="2" conaffinity="0"/>
        </default>
        <default class="wheel_tread">
          <geom contype="0" conaffinity="2"/>
        </default>
      </default>
      <default class="steer">
        <!-- armature: rotor inertia of the direct-drive steering motor (assumed). -->
        <joint type="hinge" axis="0 0 1" armature="1e-4" damping="0.002"/>
        <!-- Steering servo: 20 N m/rad, 0.08 N m s/rad: lag kv/kp = 4 ms, about 0.8 of critical damping. -->
        <position kp="20" kv="0.08"/>
      </default>
      <default class="roll">
        <joint type="hinge" axis="1 0 0" damping="1e-5"/>
      </default>
      <default class="preload">
        <!-- 20 kN/m spring, 5 mm towards the sphere: 100 N of preload per wheel. -->
        <joint type="slide" axis="0 0 1" stiffness="20000" springref="0.005" damping="150"/>
      </default>
    </default>
  </default>

  <worldbody>
    <!-- Sphere centre 0.25 m above the floor (assumed). -->
    <body name="base" pos="0 0 0.25" childclass="cobot3dp">
      <site name="base"/>
      <geom class="visual" type="cylinder" size="0.2 0.008" pos="0 0 -0.16" rgba="0.35 0.35 0.4 1"/>

      <body name="sphere" gravcomp="1">
        <!-- damping: rolling and bearing losses, 2 N m s/rad (assumed). -->
        <joint name="sphere" type="ball" damping="2"/>
        <!-- Hollow shell, 1 kg, R = 0.1 m: I = 2/3 m R^2. -->
        <inertial pos="0 0 0" mass="1" diaginertia="0.00667 0.00667 0.00667"/>
        <geom name="sphere" class="sphere_shell" size="0.1" rgba="0.8 0.8 0.85 1"/>
        <!-- Meridian stripes, to see the sphere turn. -->
        <geom class="visual" type="cylinder" size="0.1005 0.004" rgba="0.8 0.2 0.2 1"/>
        <geom class="visual" type="cylinder" size="0.1005 0.004" euler="1.5708 0 0" rgba="0.2 0.6 0.2 1"/>
        <geom class="visual" type="cylinder" size="0.1005 0.004" euler="0 1.5708 0" rgba="0.2 0.3 0.8 1"/>

        <body name="link1" gravcomp="1">
          <!-- The first link sits on a bearing on the sphere's top: free in yaw, carried in roll and
               pitch. yaw_bearing = -p theta3 (equality below). -->
          <joint name="yaw_bearing" type="hinge" axis="0 0 1"/>
          <inertial pos="0 0 0.25" mass="0.3" diaginertia="0.0023 0.0023 0.00002"/>
          <geom class="visual" type="capsule" fromto="0 0 0.1 0 0 0.4" size="0.012" rgba="0.9 0.6 0.1 1"/>

          <body name="link2" gravcomp="1" pos="0 0 0.4">
            <!-- Elbow: theta3 about -y; at theta3 = 0 the second link points along +x (L1 = 0.4 m). -->
            <joint name="elbow" type="hinge" axis="0 -1 0"/>
            <inertial pos="0.125 0 0" mass="0.2" diaginertia="0.00001 0.0011 0.0011"/>
            <geom class="visual" type="capsule" fromto="0 0 0 0.25 0 0" size="0.01" rgba="0.9 0.6 0.1 1"/>

            <body name="handle" gravcomp="1" pos="0.25 0 0">
              <!-- The handle and its force sensor (the paper's ATI Mini45) at the end of L2 = 0.25 m. -->
              <inertial pos="0 0 0" mass="0.01" diaginertia="2e-6 2e-6 2e-6"/>
              <geom class="visual" size="0.02" rgba="0.1 0.1 0.1 1"/>
              <site name="handle"/>
            </body>
          </body>
        </body>
      </body>

      <!-- Two-axis holding joint (the paper's CMS joint): roll theta1 about -x, pitch theta2 about the
           rolled -y. Its last body is welded to link1, which fixes the link's yaw. -->
      <body name="hold_roll" gravcomp="1">
        <joint name="roll" type="hinge" axis="-1 0 0"/>
        <inertial pos="0 0 0" mass="0.05" diaginertia="1e-4 1e-4 1e-4"/>
        <geom class="visual" type="capsule" fromto="-0.13 0 0 0.13 0 0" size="0.005" rgba="0.3 0.3 0.3 1"/>
        <body name="hold_pitch" gravcomp="1">
          <joint name="pitch" type="hinge" axis="0 -1 0"/>
          <inertial pos="0 0 0" mass="0.05" diaginertia="1e-4 1e-4 1e-4"/>
          <geom class="visual" type="capsule" fromto="0 -0.12 0 0 0.12 0" size="0.005" rgba="0.3 0.3 0.3 1"/>
        </body>
      </body>

      <!-- Wheel assemblies. Wheel i touches the sphere at the script's w_(i+1); its mount frame has
           x = w_(i-1) (axle at phi_i = 0), y = w_i (axle at phi_i = 90 deg), z = -w_(i+1) (steering axis,
           through the contact). Mount origin: the wheel centre, (R + r) = 0.125 m along w_(i+1). -->
      <body name="wheel1_mount" gravcomp="1" pos="-0.102062073 0 -0.0721687836"
            xyaxes="0.40824829 -0.707106781 -0.577350269 0.40824829 0.707106781 -0.577350269">
        <joint name="wheel1_preload" class="preload"/>
        <inertial pos="0 0 0" mass="0.2" diaginertia="1e-4 1e-4 1e-4"/>
        <geom class="visual" type="box" size="0.012 0.012 0.02" pos="0 0 -0.05" rgba="0.3 0.3 0.3 1"/>
        <body name="wheel1_fork" gravcomp="1">
          <joint name="wheel1_steer" class="steer"/>
          <inertial pos="0 0 -0.02" mass="0.05" diaginertia="1e-5 1e-5 1e-5"/>
          <geom class="visual" type="box" size="0.004 0.018 0.012" pos="0.014 0 -0.02" rgba="0.5 0.5 0.5 1"/>
          <geom class="visual" type="box" size="0.004 0.018 0.012" pos="-0.014 0 -0.02" rgba="0.5 0.5 0.5 1"/>
          <body name="wheel1" gravcomp="1">
            <joint name="wheel1_roll" class="roll"/>
            <!-- 50 g disc of radius 25 mm: I = m r^2 / 2 about the axle, m r^2 / 4 (+ the tread width) across. -->
            <inertial pos="0 0 0" mass="0.05" diaginertia="1.5625e-5 8e-6 8e-6"/>
            <geom name="wheel1" class="wheel_tread" size="0.025"/>
            <geom class="visual" type="cylinder" size="0.025 0.006" euler="0 1.5708 0" rgba="0.1 0.1 0.1 1"/>
            <geom class="visual" type="box" size="0.0065 0.02 0.002" rgba="0.9 0.9 0.2 1"/>
          </body>
        </body>
      </body>

      <body name="wheel2_mount" gravcomp="1" pos="0.0510310363 -0.0883883476 -0.0721687836"
            xyaxes="0.40824829 0.707106781 -0.577350269 -0.816496581 0 -0.577350269">
        <joint name="wheel2_preload" class="preload"/>
        <inertial pos="0 0 0" mass="0.2" diaginertia="1e-4 1e-4 1e-4"/>
        <geom class="visual" type="box" size="0.012 0.012 0.02" pos="0 0 -0.05" rgba="0.3 0.3 0.3 1"/>
        <body name="wheel2_fork" gravcomp="1">
          <joint name="wheel2_steer" class="steer"/>
          <inertial pos="0 0 -0.02" mass="0.05" diaginertia="1e-5 1e-5 1e-5"/>
          <geom class="visual" type="box" size="0.004 0.018 0.012" pos="0.014 0 -0.02" rgba="0.5 0.5 0.5 1"/>
          <geom class="visual" type="box" size="0.004 0.018 0.012" pos="-0.014 0 -0.02" rgba="0.5 0.5 0.5 1"/>
          <body name="wheel2" gravcomp="1">
            <joint name="wheel2_roll" class="roll"/>
            <inertial pos="0 0 0" mass="0.05" diaginertia="1.5625e-5 8e-6 8e-6"/>
            <geom name="wheel2" class="wheel_tread" size="0.025"/>
            <geom class="visual" type="cylinder" size="0.025 0.006" euler="0 1.5708 0" rgba="0.1 0.1 0.1 1"/>
            <geom class="visual" type="box" size="0.0065 0.02 0.002" rgba="0.9 0.9 0.2 1"/>
          </body>
        </body>
      </body>

      <body name="wheel3_mount" gravcomp="1" pos="0.0510310363 0.0883883476 -0.0721687836"
            xyaxes="-0.816496581 0 -0.577350269 0.40824829 -0.707106781 -0.577350269">
        <joint name="wheel3_preload" class="preload"/>
        <inertial pos="0 0 0" mass="0.2" diaginertia="1e-4 1e-4 1e-4"/>
        <geom class="visual" type="box" size="0.012 0.012 0.02" pos="0 0 -0.05" rgba="0.3 0.3 0.3 1"/>
        <body name="wheel3_fork" gravcomp="1">
          <joint name="wheel3_steer" class="steer"/>
          <inertial pos="0 0 -0.02" mass="0.05" diaginertia="1e-5 1e-5 1e-5"/>
          <geom class="visual" type="box" size="0.004 0.018 0.012" pos="0.014 0 -0.02" rgba="0.5 0.5 0.5 1"/>
          <geom class="visual" type="box" size="0.004 0.018 0.012" pos="-0.014 0 -0.02" rgba="0.5 0.5 0.5 1"/>
          <body name="wheel3" gravcomp="1">
            <joint name="wheel3_roll" class="roll"/>
            <inertial pos="0 0 0" mass="0.05" diaginertia="1.5625e-5 8e-6 8e-6"/>
            <geom name="wheel3" class="wheel_tread" size="0.025"/>
            <geom class="visual" type="cylinder" size="0.025 0.006" euler="0 1.5708 0" rgba="0.1 0.1 0.1 1"/>
            <geom class="visual" type="box" size="0.0065 0.02 0.002" rgba="0.9 0.9 0.2 1"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <equality>
    <!-- The holding joint fixes the first link's yaw. -->
    <weld name="hold" body1="hold_pitch" body2="link1" solref="0.002 1" solimp="0.95 0.99 0.001"/>
    <!-- The cable: yaw_bearing = -p theta3 with p = 2, i.e. sphere yaw relative to link1 = 2 theta3. -->
    <joint name="cable" joint1="yaw_bearing" joint2="elbow" polycoef="0 -2 0 0 0"
           solref="0.002 1" solimp="0.95 0.99 0.001"/>
  </equality>

  <actuator>
    <position name="wheel1_steer" joint="wheel1_steer" class="steer"/>
    <position name="wheel2_steer" joint="wheel2_steer" class="steer"/>
    <position name="wheel3_steer" joint="wheel3_steer" class="steer"/>
  </actuator>

  <sensor>
    <force name="handle_force" site="handle"/>
    <framepos name="handle_pos" objtype="site" objname="handle" reftype="site" refname="base"/>
  </sensor>

  <!-- Home: the arm at theta = 0 (handle at (250, 0, 400) mm, the script's s = 0), the wheels steered for
       the script's line direction (1, 1, 1) (phi = -146.71, -141.04, -117.96 deg) and the preload
       springs settled (24 um: the contact's own compliance under 100 N). -->
  <keyframe>
    <key name="home"
         qpos="1 0 0 0  0 0  0 0  2.4e-05 -2.56063205 0  2.4e-05 -2.46167773 0  2.4e-05 -2.05880109 0"
         ctrl="-2.56063205 -2.46167773 -2.05880109"/>
  </keyframe>
</mujoco>
