<mujoco model="rss6">
  <!--
    6-RSS parallel platform (SPEC section 3): six crank-rod chains closed by <connect> equalities.
    Units SI. Frames, dimensions and the source of every number: README.md. The kinematics that this
    model must agree with are in cell/platform.py (tests/test_platform_model.py checks it).

    Every name is short and local (crank1, rod1, platform, top) so that MjSpec.attach(prefix=...) can
    place the model in a cell; every default class starts with "rss6" for the same reason.
  -->
  <compiler angle="radian" autolimits="true"/>

  <!--
    1 ms steps with implicitfast: the connect rows are stiff (solref timeconst 2 ms, the smallest that
    MuJoCo accepts at this step) and the crank servos are damped implicitly. An attaching cell must keep
    a step of 1 ms or less.
  -->
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 -9.81"/>

  <default>
    <default class="rss6">
      <!-- Stiff closure: timeconst 2 ms (= 2 timesteps), critically damped, impedance 0.99..0.999 over
           1 mm, so the rods stay closed to ~6e-7 m under the platform's weight. -->
      <equality solref="0.002 1" solimp="0.999 0.9999 0.001 0.5 2"/>
      <site group="4" size="0.004" rgba="1 0.3 0.3 1"/>
      <default class="rss6_visual">
        <geom group="2" contype="0" conaffinity="0" density="0" material="rss6_metal"/>
        <default class="rss6_motor">
          <geom type="cylinder" size="0.022" material="rss6_dark"/>
        </default>
        <default class="rss6_bracket">
          <geom type="box" size="0.014 0.014 0.011" material="rss6_dark"/>
        </default>
        <default class="rss6_hub">
          <!-- 0.1 kg steel hub clamped on the gearbox shaft -->
          <geom type="cylinder" size="0.012 0.010" mass="0.1"/>
        </default>
        <default class="rss6_arm">
          <!-- 40 mm crank (paper r), 0.1 kg -->
          <geom type="capsule" size="0.007" fromto="0 0 0 0.04 0 0" mass="0.1"/>
        </default>
        <default class="rss6_rod">
          <!-- 160 mm rod, ball centre to ball centre (paper L), 0.08 kg aluminium tube -->
          <geom type="capsule" size="0.005" fromto="0 0 0 0 0 0.16" mass="0.08" material="rss6_light"/>
        </default>
        <default class="rss6_ball">
          <!-- rod-end and ball-joint housings, 0.02 kg each -->
          <geom type="sphere" size="0.009" mass="0.02" material="rss6_dark"/>
        </default>
        <default class="rss6_stud">
          <!-- ball stud from the top joint centre up to the plate's underside, 0.02 kg -->
          <geom type="cylinder" size="0.005" mass="0.02" material="rss6_dark"/>
        </default>
        <default class="rss6_plate">
          <!-- 15 mm aluminium plate, radius 125 mm: 2700 kg/m^3 * pi * 0.125^2 * 0.015 = 2.0 kg -->
          <geom type="cylinder" size="0.125 0.0075" pos="0 0 0.0175" mass="2.0" material="rss6_light"/>
        </default>
      </default>
      <!-- contype 2 / conaffinity 1: never with each other (2 &amp; 1 = 0), always with the cell's default
           geoms (contype 1), so the arm and the head can hit the platform but the chains do not jam. -->
      <default class="rss6_collision">
        <geom group="3" contype="2" conaffinity="1" density="0" rgba="0.9 0.5 0.2 0.3"/>
        <default class="rss6_motor_collision">
          <geom type="cylinder" size="0.022"/>
        </default>
        <default class="rss6_arm_collision">
          <geom type="capsule" size="0.007" fromto="0 0 0 0.04 0 0"/>
        </default>
        <default class="rss6_rod_collision">
          <!-- shortened by the ball radius at each end so a rod never touches its own joints -->
          <geom type="capsule" size="0.006" fromto="0 0 0.012 0 0 0.148"/>
        </default>
        <default class="rss6_plate_collision">
          <geom type="cylinder" size="0.125 0.0075" pos="0 0 0.0175"/>
        </default>
      </default>
      <default class="rss6_marker">
        <site type="sphere"/>
      </default>
      <default class="rss6_crank">
        <!--
          Crank hinge about the crank body's z = the motor shaft. Range +-90 deg about home (theta = 0,
          crank horizontal). Armature 0.05 kg m^2: a 2e-5 kg m^2 servo rotor behind a 50:1 gearbox.
          Damping 0.5 N m s/rad: gearbox viscous loss.
          Position servo: kp 2000 N m/rad (1 mrad, i.e. 0.04 mm at the crank tip, per 2 N m of load),
          kv 20 N m s/rad (about critical with the armature: 2 sqrt(2000 * 0.05) = 20),
          force range +-30 N m (a 0.6 N m servo through 50:1), as for a 710LP-class electric base.
        -->
        <joint type="hinge" axis="0 0 1" range="-1.5707963 1.5707963" armature="0.05" damping="0.5"/>
        <position kp="2000" kv="20" forcerange="-30 30" ctrlrange="-1.5707963 1.5707963"/>
      </default>
      <default class="rss6_rod_ball">
        <!--
          Ball joint at the crank tip. A rod between two ball joints also spins freely about its own axis;
          that idle DOF has almost no inertia (about 1e-6 kg m^2), so armature 1e-5 kg m^2 and damping
          1e-3 N m s/rad keep it well conditioned and still. No range: MuJoCo's ball limit would count
          that spin too; the cone limits are enforced by cell.platform.ik instead.
        -->
        <joint type="ball" armature="1e-5" damping="1e-3"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="rss6_metal" rgba="0.62 0.64 0.68 1"/>
    <material name="rss6_dark" rgba="0.18 0.19 0.21 1"/>
    <material name="rss6_light" rgba="0.82 0.83 0.85 1"/>
  </asset>

  <worldbody>
    <!--
      The platform base frame: origin at the centre of the base hexagon on the deck's top face, which is
      the plane of the six crank axes (paper Eq. 2, Y = 0); z up, x = paper X, y = -paper Z.
      The base is static: a 50 mm deck (radius 100 mm) on a 10 mm floor plate (radius 210 mm) below the
      cranks' sweep (a crank tip reaches z = -40 mm at theta = -90 deg), and six motors outside the deck.
    -->
    <body name="base" childclass="rss6">
      <site name="base" class="rss6_marker" size="0.006"/>
      <geom name="deck" class="rss6_visual" type="cylinder" size="0.1 0.025" pos="0 0 -0.025"/>
      <geom class="rss6_collision" type="cylinder" size="0.1 0.025" pos="0 0 -0.025"/>
      <geom name="floor_plate" class="rss6_visual" type="cylinder" size="0.21 0.005" pos="0 0 -0.055"
            material="rss6_dark"/>
      <geom class="rss6_collision" type="cylinder" size="0.21 0.005" pos="0 0 -0.055"/>
      <!-- geared servo motors on the radial crank axes, behind each crank, on brackets to the floor -->
      <geom class="rss6_motor" fromto="0.13119908 0.05049855 0 0.18719447 0.07205119 0"/>
      <geom class="rss6_motor_collision" fromto="0.13119908 0.05049855 0 0.18719447 0.07205119 0"/>
      <geom class="rss6_bracket" pos="0.15919677 0.06127487 -0.036" zaxis="0.93325653 0.3592106 0"/>
      <geom class="rss6_motor" fromto="0.10933257 0.08837246 0 0.15599539 0.12608957 0"/>
      <geom class="rss6_motor_collision" fromto="0.10933257 0.08837246 0 0.15599539 0.12608957 0"/>
      <geom class="rss6_bracket" pos="0.13266398 0.10723102 -0.036" zaxis="0.77771377 0.62861856 0"/>
      <geom class="rss6_motor" fromto="-0.10933257 0.08837246 0 -0.15599539 0.12608957 0"/>
      <geom class="rss6_motor_collision" fromto="-0.10933257 0.08837246 0 -0.15599539 0.12608957 0"/>
      <geom class="rss6_bracket" pos="-0.13266398 0.10723102 -0.036" zaxis="-0.77771377 0.62861856 0"/>
      <geom class="rss6_motor" fromto="-0.13119908 0.05049855 0 -0.18719447 0.07205119 0"/>
      <geom class="rss6_motor_collision" fromto="-0.13119908 0.05049855 0 -0.18719447 0.07205119 0"/>
      <geom class="rss6_bracket" pos="-0.15919677 0.06127487 -0.036" zaxis="-0.93325653 0.3592106 0"/>
      <geom class="rss6_motor" fromto="-0.02186651 -0.13887101 0 -0.03119908 -0.19814076 0"/>
      <geom class="rss6_motor_collision" fromto="-0.02186651 -0.13887101 0 -0.03119908 -0.19814076 0"/>
      <geom class="rss6_bracket" pos="-0.0265328 -0.16850588 -0.036" zaxis="-0.15554275 -0.98782916 0"/>
      <geom class="rss6_motor" fromto="0.02186651 -0.13887101 0 0.03119908 -0.19814076 0"/>
      <geom class="rss6_motor_collision" fromto="0.02186651 -0.13887101 0 0.03119908 -0.19814076 0"/>
      <geom class="rss6_bracket" pos="0.0265328 -0.16850588 -0.036" zaxis="0.15554275 -0.98782916 0"/>
      <!-- leg 1: anchor A1 (paper Eq. 2), hinge axis = crank z = -radial; crank x = zero direction h1 -->
      <body name="crank1" pos="0.12 0.04618802 0" quat="0.58292594 0.58292594 -0.40024661 -0.40024661">
        <joint name="crank1" class="rss6_crank"/>
        <geom class="rss6_hub"/>
        <geom class="rss6_arm"/>
        <geom class="rss6_arm_collision"/>
        <site name="crank1_tip" class="rss6_marker" pos="0.04 0 0"/>
        <!-- rod 1: z along the home rod direction, which leans 17.3 deg out of the crank plane toward the centre -->
        <body name="rod1" pos="0.04 0 0" quat="0.074835062 0.0550272 0.589839132 0.802160532">
          <joint name="rod1" class="rss6_rod_ball"/>
          <geom class="rss6_rod"/>
          <geom class="rss6_rod_collision"/>
          <geom class="rss6_ball" pos="0 0 0"/>
          <geom class="rss6_ball" pos="0 0 0.16"/>
          <site name="rod1_tip" class="rss6_marker" pos="0 0 0.16"/>
        </body>
      </body>
      <!-- leg 2: anchor A2 (paper Eq. 2), hinge axis = crank z = +radial; crank x = zero direction h2 -->
      <body name="crank2" pos="0.1 0.08082904 0" quat="0.304705367 0.304705367 0.638086702 0.638086702">
        <joint name="crank2" class="rss6_crank"/>
        <geom class="rss6_hub"/>
        <geom class="rss6_arm"/>
        <geom class="rss6_arm_collision"/>
        <site name="crank2_tip" class="rss6_marker" pos="0.04 0 0"/>
        <!-- rod 2: z along the home rod direction, which leans 17.3 deg out of the crank plane toward the centre -->
        <body name="rod2" pos="0.04 0 0" quat="0.0550272 0.074835062 0.802160532 0.589839132">
          <joint name="rod2" class="rss6_rod_ball"/>
          <geom class="rss6_rod"/>
          <geom class="rss6_rod_collision"/>
          <geom class="rss6_ball" pos="0 0 0"/>
          <geom class="rss6_ball" pos="0 0 0.16"/>
          <site name="rod2_tip" class="rss6_marker" pos="0 0 0.16"/>
        </body>
      </body>
      <!-- leg 3: anchor A3 (paper Eq. 2), hinge axis = crank z = -radial; crank x = zero direction h3 -->
      <body name="crank3" pos="-0.1 0.08082904 0" quat="0.638086702 0.638086702 0.304705367 0.304705367">
        <joint name="crank3" class="rss6_crank"/>
        <geom class="rss6_hub"/>
        <geom class="rss6_arm"/>
        <geom class="rss6_arm_collision"/>
        <site name="crank3_tip" class="rss6_marker" pos="0.04 0 0"/>
        <!-- rod 3: z along the home rod direction, which leans 17.3 deg out of the crank plane toward the centre -->
        <body name="rod3" pos="0.04 0 0" quat="0.074835062 0.0550272 0.589839132 0.802160532">
          <joint name="rod3" class="rss6_rod_ball"/>
          <geom class="rss6_rod"/>
          <geom class="rss6_rod_collision"/>
          <geom class="rss6_ball" pos="0 0 0"/>
          <geom class="rss6_ball" pos="0 0 0.16"/>
          <site name="rod3_tip" class="rss6_marker" pos="0 0 0.16"/>
        </body>
      </body>
      <!-- leg 4: anchor A4 (paper Eq. 2), hinge axis = crank z = +radial; crank x = zero direction h4 -->
      <body name="crank4" pos="-0.12 0.04618802 0" quat="0.40024661 0.40024661 -0.58292594 -0.58292594">
        <joint name="crank4" class="rss6_crank"/>
        <geom class="rss6_hub"/>
        <geom class="rss6_arm"/>
        <geom class="rss6_arm_collision"/>
        <site name="crank4_tip" class="rss6_marker" pos="0.04 0 0"/>
        <!-- rod 4: z along the home rod direction, which leans 17.3 deg out of the crank plane toward the centre -->
        <body name="rod4" pos="0.04 0 0" quat="0.0550272 0.074835062 0.802160532 0.589839132">
          <joint name="rod4" class="rss6_rod_ball"/>
          <geom class="rss6_rod"/>
          <geom class="rss6_rod_collision"/>
          <geom class="rss6_ball" pos="0 0 0"/>
          <geom class="rss6_ball" pos="0 0 0.16"/>
          <site name="rod4_tip" class="rss6_marker" pos="0 0 0.16"/>
        </body>
      </body>
      <!-- leg 5: anchor A5 (paper Eq. 2), hinge axis = crank z = -radial; crank x = zero direction h5 -->
      <body name="crank5" pos="-0.02 -0.12701706 0" quat="0.055160762 0.055160762 0.704951977 0.704951977">
        <joint name="crank5" class="rss6_crank"/>
        <geom class="rss6_hub"/>
        <geom class="rss6_arm"/>
        <geom class="rss6_arm_collision"/>
        <site name="crank5_tip" class="rss6_marker" pos="0.04 0 0"/>
        <!-- rod 5: z along the home rod direction, which leans 17.3 deg out of the crank plane toward the centre -->
        <body name="rod5" pos="0.04 0 0" quat="0.074835062 0.0550272 0.589839132 0.802160532">
          <joint name="rod5" class="rss6_rod_ball"/>
          <geom class="rss6_rod"/>
          <geom class="rss6_rod_collision"/>
          <geom class="rss6_ball" pos="0 0 0"/>
          <geom class="rss6_ball" pos="0 0 0.16"/>
          <site name="rod5_tip" class="rss6_marker" pos="0 0 0.16"/>
        </body>
      </body>
      <!-- leg 6: anchor A6 (paper Eq. 2), hinge axis = crank z = +radial; crank x = zero direction h6 -->
      <body name="crank6" pos="0.02 -0.12701706 0" quat="0.704951977 0.704951977 0.055160762 0.055160762">
        <joint name="crank6" class="rss6_crank"/>
        <geom class="rss6_hub"/>
        <geom class="rss6_arm"/>
        <geom class="rss6_arm_collision"/>
        <site name="crank6_tip" class="rss6_marker" pos="0.04 0 0"/>
        <!-- rod 6: z along the home rod direction, which leans 17.3 deg out of the crank plane toward the centre -->
        <body name="rod6" pos="0.04 0 0" quat="0.0550272 0.074835062 0.802160532 0.589839132">
          <joint name="rod6" class="rss6_rod_ball"/>
          <geom class="rss6_rod"/>
          <geom class="rss6_rod_collision"/>
          <geom class="rss6_ball" pos="0 0 0"/>
          <geom class="rss6_ball" pos="0 0 0.16"/>
          <site name="rod6_tip" class="rss6_marker" pos="0 0 0.16"/>
        </body>
      </body>
    </body>

    <!--
      The moving platform, a free body assembled at home: level, centred, top frame at z = 0.15008887 m
      (every crank at theta = 0). Its frame is the `top` frame: the centre of the top hexagon in the plane
      of the top ball-joint centres. The plate's top face, where the rotary stage mounts, is 25 mm above
      `top` (site `mount`): the balls sit 10 mm under the 15 mm plate.
    -->
    <body name="platform" pos="0 0 0.15008887" childclass="rss6">
      <freejoint name="platform"/>
      <geom name="plate" class="rss6_plate"/>
      <geom class="rss6_plate_collision"/>
      <site name="top" size="0.006"/>
      <site name="mount" class="rss6_marker" pos="0 0 0.025"/>
      <!-- top anchors T1..T6 (paper Eq. 4), with their ball studs -->
      <site name="anchor1" class="rss6_marker" pos="0.1 -0.03464102 0"/>
      <geom class="rss6_stud" fromto="0.1 -0.03464102 0 0.1 -0.03464102 0.01"/>
      <site name="anchor2" class="rss6_marker" pos="0.02 0.10392305 0"/>
      <geom class="rss6_stud" fromto="0.02 0.10392305 0 0.02 0.10392305 0.01"/>
      <site name="anchor3" class="rss6_marker" pos="-0.02 0.10392305 0"/>
      <geom class="rss6_stud" fromto="-0.02 0.10392305 0 -0.02 0.10392305 0.01"/>
      <site name="anchor4" class="rss6_marker" pos="-0.1 -0.03464102 0"/>
      <geom class="rss6_stud" fromto="-0.1 -0.03464102 0 -0.1 -0.03464102 0.01"/>
      <site name="anchor5" class="rss6_marker" pos="-0.08 -0.06928203 0"/>
      <geom class="rss6_stud" fromto="-0.08 -0.06928203 0 -0.08 -0.06928203 0.01"/>
      <site name="anchor6" class="rss6_marker" pos="0.08 -0.06928203 0"/>
      <geom class="rss6_stud" fromto="0.08 -0.06928203 0 0.08 -0.06928203 0.01"/>
    </body>
  </worldbody>

  <!-- Loop closures: each rod tip meets its top anchor (a ball joint as 3 constraint rows). -->
  <equality>
    <connect name="leg1" class="rss6" site1="rod1_tip" site2="anchor1"/>
    <connect name="leg2" class="rss6" site1="rod2_tip" site2="anchor2"/>
    <connect name="leg3" class="rss6" site1="rod3_tip" site2="anchor3"/>
    <connect name="leg4" class="rss6" site1="rod4_tip" site2="anchor4"/>
    <connect name="leg5" class="rss6" site1="rod5_tip" site2="anchor5"/>
    <connect name="leg6" class="rss6" site1="rod6_tip" site2="anchor6"/>
  </equality>

  <!-- Linked bodies never collide (the bitmasks already prevent it; these say which bodies are linked). -->
  <contact>
    <exclude body1="base" body2="platform"/>
    <exclude body1="base" body2="crank1"/>
    <exclude body1="crank1" body2="rod1"/>
    <exclude body1="rod1" body2="platform"/>
    <exclude body1="base" body2="crank2"/>
    <exclude body1="crank2" body2="rod2"/>
    <exclude body1="rod2" body2="platform"/>
    <exclude body1="base" body2="crank3"/>
    <exclude body1="crank3" body2="rod3"/>
    <exclude body1="rod3" body2="platform"/>
    <exclude body1="base" body2="crank4"/>
    <exclude body1="crank4" body2="rod4"/>
    <exclude body1="rod4" body2="platform"/>
    <exclude body1="base" body2="crank5"/>
    <exclude body1="crank5" body2="rod5"/>
    <exclude body1="rod5" body2="platform"/>
    <exclude body1="base" body2="crank6"/>
    <exclude body1="crank6" body2="rod6"/>
    <exclude body1="rod6" body2="platform"/>
  </contact>

  <actuator>
    <position name="crank1" joint="crank1" class="rss6_crank"/>
    <position name="crank2" joint="crank2" class="rss6_crank"/>
    <position name="crank3" joint="crank3" class="rss6_crank"/>
    <position name="crank4" joint="crank4" class="rss6_crank"/>
    <position name="crank5" joint="crank5" class="rss6_crank"/>
    <position name="crank6" joint="crank6" class="rss6_crank"/>
  </actuator>

  <!-- crank encoders (the 710LP reads its crank angles) -->
  <sensor>
    <jointpos name="crank1" joint="crank1"/>
    <jointpos name="crank2" joint="crank2"/>
    <jointpos name="crank3" joint="crank3"/>
    <jointpos name="crank4" joint="crank4"/>
    <jointpos name="crank5" joint="crank5"/>
    <jointpos name="crank6" joint="crank6"/>
  </sensor>

  <keyframe>
    <!-- qpos: (crank hinge, rod ball quaternion) x 6, then the platform's free joint; ctrl: crank angles -->
    <key name="home" qpos="0 1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 0 0.15008887 1 0 0 0" ctrl="0 0 0 0 0 0"/>
  </keyframe>
</mujoco>
