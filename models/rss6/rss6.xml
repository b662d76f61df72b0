<mujoco model="rss6">
  <!--
    6-RSS parallel platform (SPEC section 3): six crank-rod chains closed by <connect> equalities.
    Units SI. Frames, dimensions and the source of every number: README.md. The kinematics that this
    model must agree with are in cell/robots/rss6.py (tests/unit/robots/test_rss6_model.py checks it).
    This file is also the template of cell/sim/platform_model.py, which sets every geometric number
    below from an rss6.Geometry (for the reference geometry it gives this file back, tested).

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
      <!-- contype 2 / conaffinity 1: never with each other through the bits (2 &amp; 1 = 0), always with
           the cell's default geoms (contype 1), so the arm and the head can hit the platform; the chains'
           own collisions (rod-rod, rod-crank) are the explicit pairs in <contact>. -->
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
      <!--
        The cone limits' tendon sites and tendons (see <tendon> below): sites in group 5, hidden; a
        tendon has no stiffness, it only carries its length limit. solreflimit 5 ms, critically damped:
        stiffer than MuJoCo's default 20 ms, as the rods' cones are hard stops.
      -->
      <default class="rss6_cone">
        <site group="5" size="0.002" rgba="0.3 0.8 0.3 1"/>
        <tendon group="5" width="0.001" rgba="0.3 0.8 0.3 0.5" solreflimit="0.005 1"/>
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
          1e-3 N m s/rad keep it well conditioned and still. No range: MuJoCo's ball range would count
          that spin too, and the rod end's limit is a band (its angle out of the crank's plane), not a
          cone about one direction; the limited tendons below carry the cone limits instead.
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
      <geom name="deck_collision" class="rss6_collision" type="cylinder" size="0.1 0.025" pos="0 0 -0.025"/>
      <geom name="floor_plate" class="rss6_visual" type="cylinder" size="0.21 0.005" pos="0 0 -0.055"
            material="rss6_dark"/>
      <geom name="floor_plate_collision" class="rss6_collision" type="cylinder" size="0.21 0.005" pos="0 0 -0.055"/>
      <!-- geared servo motors on the radial crank axes, behind each crank, on brackets to the floor -->
      <geom name="motor1" class="rss6_motor" fromto="0.13119908 0.05049855 0 0.18719447 0.07205119 0"/>
      <geom name="motor1_collision" class="rss6_motor_collision" fromto="0.13119908 0.05049855 0 0.18719447 0.07205119 0"/>
      <geom name="bracket1" class="rss6_bracket" pos="0.15919677 0.06127487 -0.036" zaxis="0.93325653 0.3592106 0"/>
      <geom name="motor2" class="rss6_motor" fromto="0.10933257 0.08837246 0 0.15599539 0.12608957 0"/>
      <geom name="motor2_collision" class="rss6_motor_collision" fromto="0.10933257 0.08837246 0 0.15599539 0.12608957 0"/>
      <geom name="bracket2" class="rss6_bracket" pos="0.13266398 0.10723102 -0.036" zaxis="0.77771377 0.62861856 0"/>
      <geom name="motor3" class="rss6_motor" fromto="-0.10933257 0.08837246 0 -0.15599539 0.12608957 0"/>
      <geom name="motor3_collision" class="rss6_motor_collision" fromto="-0.10933257 0.08837246 0 -0.15599539 0.12608957 0"/>
      <geom name="bracket3" class="rss6_bracket" pos="-0.13266398 0.10723102 -0.036" zaxis="-0.77771377 0.62861856 0"/>
      <geom name="motor4" class="rss6_motor" fromto="-0.13119908 0.05049855 0 -0.18719447 0.07205119 0"/>
      <geom name="motor4_collision" class="rss6_motor_collision" fromto="-0.13119908 0.05049855 0 -0.18719447 0.07205119 0"/>
      <geom name="bracket4" class="rss6_bracket" pos="-0.15919677 0.06127487 -0.036" zaxis="-0.93325653 0.3592106 0"/>
      <geom name="motor5" class="rss6_motor" fromto="-0.02186651 -0.13887101 0 -0.03119908 -0.19814076 0"/>
      <geom name="motor5_collision" class="rss6_motor_collision" fromto="-0.02186651 -0.13887101 0 -0.03119908 -0.19814076 0"/>
      <geom name="bracket5" class="rss6_bracket" pos="-0.0265328 -0.16850588 -0.036" zaxis="-0.15554275 -0.98782916 0"/>
      <geom name="motor6" class="rss6_motor" fromto="0.02186651 -0.13887101 0 0.03119908 -0.19814076 0"/>
      <geom name="motor6_collision" class="rss6_motor_collision" fromto="0.02186651 -0.13887101 0 0.03119908 -0.19814076 0"/>
      <geom name="bracket6" class="rss6_bracket" pos="0.0265328 -0.16850588 -0.036" zaxis="0.15554275 -0.98782916 0"/>
      <!-- leg 1: anchor A1 (paper Eq. 2), hinge axis = crank z = -radial; crank x = zero direction h1 -->
      <body name="crank1" pos="0.12 0.04618802 0" quat="0.58292594 0.58292594 -0.40024661 -0.40024661">
        <joint name="crank1" class="rss6_crank"/>
        <geom name="hub1" class="rss6_hub"/>
        <geom name="crank1_arm" class="rss6_arm"/>
        <geom name="crank1_collision" class="rss6_arm_collision"/>
        <site name="crank1_tip" class="rss6_marker" pos="0.04 0 0"/>
        <site name="crank1_cone" class="rss6_cone" pos="0.04 0 0.04"/>
        <!-- rod 1: z along the home rod direction, which leans 17.3 deg out of the crank plane toward the centre -->
        <body name="rod1" pos="0.04 0 0" quat="0.074835062 0.0550272 0.589839132 0.802160532">
          <joint name="rod1" class="rss6_rod_ball"/>
          <geom name="rod1_tube" class="rss6_rod"/>
          <geom name="rod1_collision" class="rss6_rod_collision"/>
          <geom name="rod1_ball_bottom" class="rss6_ball" pos="0 0 0"/>
          <geom name="rod1_ball_top" class="rss6_ball" pos="0 0 0.16"/>
          <site name="rod1_tip" class="rss6_marker" pos="0 0 0.16"/>
          <site name="rod1_cone_bottom" class="rss6_cone" pos="0 0 0.04"/>
          <site name="rod1_cone_top" class="rss6_cone" pos="0 0 0.12"/>
        </body>
      </body>
      <!-- leg 2: anchor A2 (paper Eq. 2), hinge axis = crank z = +radial; crank x = zero direction h2 -->
      <body name="crank2" pos="0.1 0.08082904 0" quat="0.304705367 0.304705367 0.638086702 0.638086702">
        <joint name="crank2" class="rss6_crank"/>
        <geom name="hub2" class="rss6_hub"/>
        <geom name="crank2_arm" class="rss6_arm"/>
        <geom name="crank2_collision" class="rss6_arm_collision"/>
        <site name="crank2_tip" class="rss6_marker" pos="0.04 0 0"/>
        <site name="crank2_cone" class="rss6_cone" pos="0.04 0 0.04"/>
        <!-- rod 2: z along the home rod direction, which leans 17.3 deg out of the crank plane toward the centre -->
        <body name="rod2" pos="0.04 0 0" quat="0.0550272 0.074835062 0.802160532 0.589839132">
          <joint name="rod2" class="rss6_rod_ball"/>
          <geom name="rod2_tube" class="rss6_rod"/>
          <geom name="rod2_collision" class="rss6_rod_collision"/>
          <geom name="rod2_ball_bottom" class="rss6_ball" pos="0 0 0"/>
          <geom name="rod2_ball_top" class="rss6_ball" pos="0 0 0.16"/>
          <site name="rod2_tip" class="rss6_marker" pos="0 0 0.16"/>
          <site name="rod2_cone_bottom" class="rss6_cone" pos="0 0 0.04"/>
          <site name="rod2_cone_top" class="rss6_cone" pos="0 0 0.12"/>
        </body>
      </body>
      <!-- leg 3: anchor A3 (paper Eq. 2), hinge axis = crank z = -radial; crank x = zero direction h3 -->
      <body name="crank3" pos="-0.1 0.08082904 0" quat="0.638086702 0.638086702 0.304705367 0.304705367">
        <joint name="crank3" class="rss6_crank"/>
        <geom name="hub3" class="rss6_hub"/>
        <geom name="crank3_arm" class="rss6_arm"/>
        <geom name="crank3_collision" class="rss6_arm_collision"/>
        <site name="crank3_tip" class="rss6_marker" pos="0.04 0 0"/>
        <site name="crank3_cone" class="rss6_cone" pos="0.04 0 0.04"/>
        <!-- rod 3: z along the home rod direction, which leans 17.3 deg out of the crank plane toward the centre -->
        <body name="rod3" pos="0.04 0 0" quat="0.074835062 0.0550272 0.589839132 0.802160532">
          <joint name="rod3" class="rss6_rod_ball"/>
          <geom name="rod3_tube" class="rss6_rod"/>
          <geom name="rod3_collision" class="rss6_rod_collision"/>
          <geom name="rod3_ball_bottom" class="rss6_ball" pos="0 0 0"/>
          <geom name="rod3_ball_top" class="rss6_ball" pos="0 0 0.16"/>
          <site name="rod3_tip" class="rss6_marker" pos="0 0 0.16"/>
          <site name="rod3_cone_bottom" class="rss6_cone" pos="0 0 0.04"/>
          <site name="rod3_cone_top" class="rss6_cone" pos="0 0 0.12"/>
        </body>
      </body>
      <!-- leg 4: anchor A4 (paper Eq. 2), hinge axis = crank z = +radial; crank x = zero direction h4 -->
      <body name="crank4" pos="-0.12 0.04618802 0" quat="0.40024661 0.40024661 -0.58292594 -0.58292594">
        <joint name="crank4" class="rss6_crank"/>
        <geom name="hub4" class="rss6_hub"/>
        <geom name="crank4_arm" class="rss6_arm"/>
        <geom name="crank4_collision" class="rss6_arm_collision"/>
        <site name="crank4_tip" class="rss6_marker" pos="0.04 0 0"/>
        <site name="crank4_cone" class="rss6_cone" pos="0.04 0 0.04"/>
        <!-- rod 4: z along the home rod direction, which leans 17.3 deg out of the crank plane toward the centre -->
        <body name="rod4" pos="0.04 0 0" quat="0.0550272 0.074835062 0.802160532 0.589839132">
          <joint name="rod4" class="rss6_rod_ball"/>
          <geom name="rod4_tube" class="rss6_rod"/>
          <geom name="rod4_collision" class="rss6_rod_collision"/>
          <geom name="rod4_ball_bottom" class="rss6_ball" pos="0 0 0"/>
          <geom name="rod4_ball_top" class="rss6_ball" pos="0 0 0.16"/>
          <site name="rod4_tip" class="rss6_marker" pos="0 0 0.16"/>
          <site name="rod4_cone_bottom" class="rss6_cone" pos="0 0 0.04"/>
          <site name="rod4_cone_top" class="rss6_cone" pos="0 0 0.12"/>
        </body>
      </body>
      <!-- leg 5: anchor A5 (paper Eq. 2), hinge axis = crank z = -radial; crank x = zero direction h5 -->
      <body name="crank5" pos="-0.02 -0.12701706 0" quat="0.055160762 0.055160762 0.704951977 0.704951977">
        <joint name="crank5" class="rss6_crank"/>
        <geom name="hub5" class="rss6_hub"/>
        <geom name="crank5_arm" class="rss6_arm"/>
        <geom name="crank5_collision" class="rss6_arm_collision"/>
        <site name="crank5_tip" class="rss6_marker" pos="0.04 0 0"/>
        <site name="crank5_cone" class="rss6_cone" pos="0.04 0 0.04"/>
        <!-- rod 5: z along the home rod direction, which leans 17.3 deg out of the crank plane toward the centre -->
        <body name="rod5" pos="0.04 0 0" quat="0.074835062 0.0550272 0.589839132 0.802160532">
          <joint name="rod5" class="rss6_rod_ball"/>
          <geom name="rod5_tube" class="rss6_rod"/>
          <geom name="rod5_collision" class="rss6_rod_collision"/>
          <geom name="rod5_ball_bottom" class="rss6_ball" pos="0 0 0"/>
          <geom name="rod5_ball_top" class="rss6_ball" pos="0 0 0.16"/>
          <site name="rod5_tip" class="rss6_marker" pos="0 0 0.16"/>
          <site name="rod5_cone_bottom" class="rss6_cone" pos="0 0 0.04"/>
          <site name="rod5_cone_top" class="rss6_cone" pos="0 0 0.12"/>
        </body>
      </body>
      <!-- leg 6: anchor A6 (paper Eq. 2), hinge axis = crank z = +radial; crank x = zero direction h6 -->
      <body name="crank6" pos="0.02 -0.12701706 0" quat="0.704951977 0.704951977 0.055160762 0.055160762">
        <joint name="crank6" class="rss6_crank"/>
        <geom name="hub6" class="rss6_hub"/>
        <geom name="crank6_arm" class="rss6_arm"/>
        <geom name="crank6_collision" class="rss6_arm_collision"/>
        <site name="crank6_tip" class="rss6_marker" pos="0.04 0 0"/>
        <site name="crank6_cone" class="rss6_cone" pos="0.04 0 0.04"/>
        <!-- rod 6: z along the home rod direction, which leans 17.3 deg out of the crank plane toward the centre -->
        <body name="rod6" pos="0.04 0 0" quat="0.0550272 0.074835062 0.802160532 0.589839132">
          <joint name="rod6" class="rss6_rod_ball"/>
          <geom name="rod6_tube" class="rss6_rod"/>
          <geom name="rod6_collision" class="rss6_rod_collision"/>
          <geom name="rod6_ball_bottom" class="rss6_ball" pos="0 0 0"/>
          <geom name="rod6_ball_top" class="rss6_ball" pos="0 0 0.16"/>
          <site name="rod6_tip" class="rss6_marker" pos="0 0 0.16"/>
          <site name="rod6_cone_bottom" class="rss6_cone" pos="0 0 0.04"/>
          <site name="rod6_cone_top" class="rss6_cone" pos="0 0 0.12"/>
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
      <geom name="plate_collision" class="rss6_plate_collision"/>
      <site name="top" size="0.006"/>
      <site name="mount" class="rss6_marker" pos="0 0 0.025"/>
      <!-- top anchors T1..T6 (paper Eq. 4), with their ball studs -->
      <site name="anchor1" class="rss6_marker" pos="0.1 -0.03464102 0"/>
      <site name="anchor1_cone" class="rss6_cone" pos="0.091407894 -0.04551571 0.037522217"/>
      <geom name="stud1" class="rss6_stud" fromto="0.1 -0.03464102 0 0.1 -0.03464102 0.01"/>
      <site name="anchor2" class="rss6_marker" pos="0.02 0.10392305 0"/>
      <site name="anchor2_cone" class="rss6_cone" pos="0.006286186 0.101919413 0.037522217"/>
      <geom name="stud2" class="rss6_stud" fromto="0.02 0.10392305 0 0.02 0.10392305 0.01"/>
      <site name="anchor3" class="rss6_marker" pos="-0.02 0.10392305 0"/>
      <site name="anchor3_cone" class="rss6_cone" pos="-0.006286186 0.101919413 0.037522217"/>
      <geom name="stud3" class="rss6_stud" fromto="-0.02 0.10392305 0 -0.02 0.10392305 0.01"/>
      <site name="anchor4" class="rss6_marker" pos="-0.1 -0.03464102 0"/>
      <site name="anchor4_cone" class="rss6_cone" pos="-0.091407894 -0.04551571 0.037522217"/>
      <geom name="stud4" class="rss6_stud" fromto="-0.1 -0.03464102 0 -0.1 -0.03464102 0.01"/>
      <site name="anchor5" class="rss6_marker" pos="-0.08 -0.06928203 0"/>
      <site name="anchor5_cone" class="rss6_cone" pos="-0.085121708 -0.056403703 0.037522217"/>
      <geom name="stud5" class="rss6_stud" fromto="-0.08 -0.06928203 0 -0.08 -0.06928203 0.01"/>
      <site name="anchor6" class="rss6_marker" pos="0.08 -0.06928203 0"/>
      <site name="anchor6_cone" class="rss6_cone" pos="0.085121708 -0.056403703 0.037522217"/>
      <geom name="stud6" class="rss6_stud" fromto="0.08 -0.06928203 0 0.08 -0.06928203 0.01"/>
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

  <!--
    Ball-joint cone limits (cell.robots.rss6.ik's, exactly: cell/sim/platform_model.py). Each tendon runs
    between two sites l = L/4 = 40 mm from a ball's centre, one on each side, so its length depends on
    that joint's angle only, never on the rod's spin:
    - cone{i}_top: rod site 40 mm below the rod tip, platform site 40 mm out along the socket axis (the
      home rod direction): length 2 l cos(phi/2), phi the rod's angle from the socket. 40 deg cone ->
      length >= 2 * 0.04 * cos(20 deg) = 0.07517541 m.
    - cone{i}_end: rod site 40 mm up the rod, crank site 40 mm along the hinge axis a from the crank
      tip: length l sqrt(2 (1 - n.a)), n the rod's direction. 40 deg rod-end misalignment,
      |n.a| <= sin 40 deg -> 0.04 sqrt(2 (1 -+ sin 40 deg)) = 0.03380946 .. 0.07250462 m.
    cone{i}_top's upper end, 3 l = 0.12 m, is never reached (both its sites are l from the centre).
  -->
  <tendon>
    <spatial name="cone1_top" class="rss6_cone" range="0.07517541 0.12">
      <site site="rod1_cone_top"/>
      <site site="anchor1_cone"/>
    </spatial>
    <spatial name="cone1_end" class="rss6_cone" range="0.03380946 0.07250462">
      <site site="rod1_cone_bottom"/>
      <site site="crank1_cone"/>
    </spatial>
    <spatial name="cone2_top" class="rss6_cone" range="0.07517541 0.12">
      <site site="rod2_cone_top"/>
      <site site="anchor2_cone"/>
    </spatial>
    <spatial name="cone2_end" class="rss6_cone" range="0.03380946 0.07250462">
      <site site="rod2_cone_bottom"/>
      <site site="crank2_cone"/>
    </spatial>
    <spatial name="cone3_top" class="rss6_cone" range="0.07517541 0.12">
      <site site="rod3_cone_top"/>
      <site site="anchor3_cone"/>
    </spatial>
    <spatial name="cone3_end" class="rss6_cone" range="0.03380946 0.07250462">
      <site site="rod3_cone_bottom"/>
      <site site="crank3_cone"/>
    </spatial>
    <spatial name="cone4_top" class="rss6_cone" range="0.07517541 0.12">
      <site site="rod4_cone_top"/>
      <site site="anchor4_cone"/>
    </spatial>
    <spatial name="cone4_end" class="rss6_cone" range="0.03380946 0.07250462">
      <site site="rod4_cone_bottom"/>
      <site site="crank4_cone"/>
    </spatial>
    <spatial name="cone5_top" class="rss6_cone" range="0.07517541 0.12">
      <site site="rod5_cone_top"/>
      <site site="anchor5_cone"/>
    </spatial>
    <spatial name="cone5_end" class="rss6_cone" range="0.03380946 0.07250462">
      <site site="rod5_cone_bottom"/>
      <site site="crank5_cone"/>
    </spatial>
    <spatial name="cone6_top" class="rss6_cone" range="0.07517541 0.12">
      <site site="rod6_cone_top"/>
      <site site="anchor6_cone"/>
    </spatial>
    <spatial name="cone6_end" class="rss6_cone" range="0.03380946 0.07250462">
      <site site="rod6_cone_bottom"/>
      <site site="crank6_cone"/>
    </spatial>
  </tendon>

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
    <!--
      The chains' internal collisions, which the contact bits above switch off: every rod with every
      other rod, and with every crank but its own (linked, excluded). Rod capsules are the rods less
      their 12 mm ball housings, so a rod never touches its own joints.
    -->
    <pair name="rod1_rod2" geom1="rod1_collision" geom2="rod2_collision"/>
    <pair name="rod1_rod3" geom1="rod1_collision" geom2="rod3_collision"/>
    <pair name="rod1_rod4" geom1="rod1_collision" geom2="rod4_collision"/>
    <pair name="rod1_rod5" geom1="rod1_collision" geom2="rod5_collision"/>
    <pair name="rod1_rod6" geom1="rod1_collision" geom2="rod6_collision"/>
    <pair name="rod2_rod3" geom1="rod2_collision" geom2="rod3_collision"/>
    <pair name="rod2_rod4" geom1="rod2_collision" geom2="rod4_collision"/>
    <pair name="rod2_rod5" geom1="rod2_collision" geom2="rod5_collision"/>
    <pair name="rod2_rod6" geom1="rod2_collision" geom2="rod6_collision"/>
    <pair name="rod3_rod4" geom1="rod3_collision" geom2="rod4_collision"/>
    <pair name="rod3_rod5" geom1="rod3_collision" geom2="rod5_collision"/>
    <pair name="rod3_rod6" geom1="rod3_collision" geom2="rod6_collision"/>
    <pair name="rod4_rod5" geom1="rod4_collision" geom2="rod5_collision"/>
    <pair name="rod4_rod6" geom1="rod4_collision" geom2="rod6_collision"/>
    <pair name="rod5_rod6" geom1="rod5_collision" geom2="rod6_collision"/>
    <pair name="rod1_crank2" geom1="rod1_collision" geom2="crank2_collision"/>
    <pair name="rod1_crank3" geom1="rod1_collision" geom2="crank3_collision"/>
    <pair name="rod1_crank4" geom1="rod1_collision" geom2="crank4_collision"/>
    <pair name="rod1_crank5" geom1="rod1_collision" geom2="crank5_collision"/>
    <pair name="rod1_crank6" geom1="rod1_collision" geom2="crank6_collision"/>
    <pair name="rod2_crank1" geom1="rod2_collision" geom2="crank1_collision"/>
    <pair name="rod2_crank3" geom1="rod2_collision" geom2="crank3_collision"/>
    <pair name="rod2_crank4" geom1="rod2_collision" geom2="crank4_collision"/>
    <pair name="rod2_crank5" geom1="rod2_collision" geom2="crank5_collision"/>
    <pair name="rod2_crank6" geom1="rod2_collision" geom2="crank6_collision"/>
    <pair name="rod3_crank1" geom1="rod3_collision" geom2="crank1_collision"/>
    <pair name="rod3_crank2" geom1="rod3_collision" geom2="crank2_collision"/>
    <pair name="rod3_crank4" geom1="rod3_collision" geom2="crank4_collision"/>
    <pair name="rod3_crank5" geom1="rod3_collision" geom2="crank5_collision"/>
    <pair name="rod3_crank6" geom1="rod3_collision" geom2="crank6_collision"/>
    <pair name="rod4_crank1" geom1="rod4_collision" geom2="crank1_collision"/>
    <pair name="rod4_crank2" geom1="rod4_collision" geom2="crank2_collision"/>
    <pair name="rod4_crank3" geom1="rod4_collision" geom2="crank3_collision"/>
    <pair name="rod4_crank5" geom1="rod4_collision" geom2="crank5_collision"/>
    <pair name="rod4_crank6" geom1="rod4_collision" geom2="crank6_collision"/>
    <pair name="rod5_crank1" geom1="rod5_collision" geom2="crank1_collision"/>
    <pair name="rod5_crank2" geom1="rod5_collision" geom2="crank2_collision"/>
    <pair name="rod5_crank3" geom1="rod5_collision" geom2="crank3_collision"/>
    <pair name="rod5_crank4" geom1="rod5_collision" geom2="crank4_collision"/>
    <pair name="rod5_crank6" geom1="rod5_collision" geom2="crank6_collision"/>
    <pair name="rod6_crank1" geom1="rod6_collision" geom2="crank1_collision"/>
    <pair name="rod6_crank2" geom1="rod6_collision" geom2="crank2_collision"/>
    <pair name="rod6_crank3" geom1="rod6_collision" geom2="crank3_collision"/>
    <pair name="rod6_crank4" geom1="rod6_collision" geom2="crank4_collision"/>
    <pair name="rod6_crank5" geom1="rod6_collision" geom2="crank5_collision"/>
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
