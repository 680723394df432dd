<!--
  6-UPS hydraulic Stewart platform: the mechanism (no floor, lights or cameras: see scene.xml).

  Geometry: hydraulics.md 3.2 ("mid-size hydraulic Stewart platform").
    base joint centres B on R_b = 1.2 m, pairs at 120 deg k +- 10 deg, in the base-joint plane;
    top joint centres P on R_p = 0.8 m, pairs at 120 deg k + 60 deg +- 10 deg, in the top-joint plane
    (z = 0 of the platform frame); leg k joins B[k] and P[k].
    Neutral pose: top-joint plane 1.1 m above the base-joint plane. The base-joint plane is 0.2 m
    above the floor (on a 0.2 m base plate), so the platform frame sits at z = 0.2 + 1.1 = 1.3 m.
    Leg length at neutral |P - B + (0, 0, 1.1)| = 1.3488 m (35.4 deg from vertical); retracted
    length 1.099 m, stroke 0.5 m, so neutral is the middle of the stroke (slide qpos = 0.2498 m).

  Sensor sites per leg (class sensor_site): legK_transducer_head (barrel) and legK_transducer_magnet
  (piston, on the rod) of the length transducer; legK_valve_port_cap/rod and legK_chamber_port_cap/rod
  where a pressure transducer can sit.

  Every joint centre is written once, as a site (legK_base on the base, legK_top on the platform);
  the barrel bodies sit at the legK_base sites (tests check that they coincide) and Python reads
  the geometry from the sites.

  Leg k (one kinematic chain, closed by an equality):
    base --[legK_u1, legK_u2: universal joint]--> legK_barrel --[legK_slide]--> legK_rod
    legK_rod's site legK_rod_end ==[legK_connect: ball joint]== platform site legK_top
  Barrel frames: origin at the base joint centre, z along the leg at the neutral pose
  (zaxis = P - B + (0, 0, 1.1)), so the hinge angles are zero at neutral and the universal joint
  works symmetrically about it. The rod frame origin is the rod-end joint centre, 1.099 m along
  the barrel z at slide qpos 0: leg length = 1.099 + slide qpos.

  The home keyframe at the end of this file is written by scripts/make_home_keyframe.py
  (inverse kinematics of the platform body's pose below); do not edit it by hand.
-->
<mujoco model="stewart_platform">
  <compiler angle="radian" autolimits="true"/>

  <!--
    5e-4 s step and implicitfast: hydraulics.md 5.3 (staggered hydraulic coupling is first order
    in the step; joint damping, i.e. the viscous leg friction, is then integrated implicitly).
  -->
  <option timestep="5e-4" integrator="implicitfast"/>

  <default>
    <default class="stewart">
      <!--
        Loop closures (docs/loop_closure.md, benchmarks/loop_closure.py): a nearly hard constraint.
        solimp 0.9999 at every violation: the soft part of MuJoCo's constraint (its regulariser
        R = (1 - d) / d A) is what damped the oil column, so it is made negligible; solref time
        constant 2 x timestep = 1e-3 s (load_platform keeps it at 2 x timestep when the timestep is
        overridden), damping ratio 0.5, i.e. reference acceleration -b v - k r with b = 1 / timestep
        and k = 1 / timestep^2: a stiff, stable correction of the drift.
        Heave free decay at 0.5 ms (0.1 ms): 27.820 Hz, damping ratio 0.0193 (27.818 Hz, 0.0193);
        without viscous friction 0.0045 (0.0045). The old "0.001 1" / "0.95 0.99 0.001" gave 27.194 Hz
        and 0.0260 (0.0127 without viscous friction) and up to 0.057 mm closure error; now at most
        0.0003 mm in every bundled scenario, at the same cost per step.
        (MuJoCo's default 0.02 s gave a 9 mm closure error and a 4.5 Hz heave mode: platform-findings.md.)
      -->
      <equality solref="0.001 0.5" solimp="0.9999 0.9999 0.001"/>
      <default class="visual">
        <!-- Leg parts, base and platform never collide: the legs cross in space but not in reality. -->
        <geom type="capsule" contype="0" conaffinity="0" group="2" density="0"/>
      </default>
      <default class="collision">
        <!-- Only the platform and the payload can touch the floor (never within the stroke). -->
        <geom contype="1" conaffinity="1" group="3" rgba="0.5 0.5 0.5 0"/>
      </default>
      <default class="u_joint">
        <!--
          Hinges unlimited: the workspace needs at most ~0.5 rad about neutral and a hinge limit
          would only add constraint rows; a real clevis allows about +-0.7 rad.
        -->
        <joint type="hinge" damping="0" armature="0"/>
      </default>
      <default class="leg_slide">
        <!--
          range: stroke 0.5 m (hydraulics.md 3.2), qpos = piston position x from full retraction.
          damping 2000 N s/m: viscous leg friction b; frictionloss 150 N: Coulomb friction F_c
          (hydraulics.md 3.2, 5.3 "where friction goes"). Both can be overridden in load_platform.
          solreflimit 2e-3 s: a firm end stop (4 x timestep) instead of MuJoCo's soft 0.02 s.
        -->
        <joint type="slide" axis="0 0 1" range="0 0.5" damping="2000" frictionloss="150"
          solreflimit="0.002 1"/>
      </default>
      <default class="sensor_site">
        <!--
          Sensor sites (issue 16, the plant side of the sensors; nothing is computed from them in
          the loop): the leg-length transducer reads head (barrel end cap) to magnet (piston), i.e.
          the piston position x + 0.119 m (1.099 - 0.93 - 0.05); the pressure transducers sit at the
          valve's A/B ports (manifold) or at the cylinder's ports, the two points a [hose] table
          tells apart (docs/hydraulics.md, "Hoses"). Drawn in group 4 (hidden by default).
        -->
        <site size="0.008" group="4" rgba="0.9 0.1 0.1 1"/>
      </default>
      <default class="leg_force">
        <!-- The hydraulic force [N] A1 p1 - A2 p2 is written to data.ctrl: gear 1, no ctrl limits. -->
        <motor gear="1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <!-- Base: static body; its frame is the centre of the base-joint plane, 0.2 m above the floor. -->
    <body name="base" pos="0 0 0.2" childclass="stewart">
      <geom name="base_plate" class="visual" type="cylinder" size="1.45 0.1" pos="0 0 -0.1"
        rgba="0.25 0.27 0.30 1"/>
      <!-- Base joint centres B [m] (hydraulics.md 3.2). -->
      <site name="leg1_base" pos="1.1818 -0.2084 0" size="0.02"/>
      <site name="leg2_base" pos="1.1818 0.2084 0" size="0.02"/>
      <site name="leg3_base" pos="-0.4104 1.1276 0" size="0.02"/>
      <site name="leg4_base" pos="-0.7713 0.9193 0" size="0.02"/>
      <site name="leg5_base" pos="-0.7713 -0.9193 0" size="0.02"/>
      <site name="leg6_base" pos="-0.4104 -1.1276 0" size="0.02"/>

      <!--
        Barrel (cylinder tube, end cap with base clevis, gland, servo valve and manifold, oil):
          tube 63.5/50 mm steel, 0.64 m: 7850 pi/4 (0.0635^2 - 0.05^2) 0.64 = 6.0 kg at 0.40 m
          end cap + clevis 2.5 kg at 0.05 m; gland head 1.5 kg at 0.72 m;
          servo valve + manifold 4.0 kg at 0.30 m (put on the axis); oil ~1.0 kg at 0.40 m
          => 15 kg, CoM 0.35 m from the base joint; transverse inertia about the CoM
          0.22 (tube) + 0.23 (cap) + 0.21 (gland) + 0.03 (valve) = 0.69 kg m^2; axial ~0.02.
        Rod (rod, piston, rod eye with spherical bearing), rod frame at the rod-end joint centre:
          rod 28 mm steel, 0.95 m: 7850 pi 0.014^2 0.95 = 4.6 kg at -0.475 m
          rod eye + bearing 2.3 kg at 0; piston + nut 1.1 kg at -0.93 m
          => 8.0 kg, CoM -0.40 m; transverse inertia 0.37 + 0.37 + 0.31 = 1.05 kg m^2; axial 0.002.
        Centres of mass on the leg axis: the leg's weight then depends only on the leg axis (the
        analytic statics in tests/test_statics.py relies on it).
      -->
      <body name="leg1_barrel" pos="1.1818 -0.2084 0" zaxis="-0.6676 -0.4044 1.1">
        <joint name="leg1_u1" class="u_joint" axis="1 0 0"/>
        <joint name="leg1_u2" class="u_joint" axis="0 1 0"/>
        <inertial pos="0 0 0.35" mass="15" diaginertia="0.69 0.69 0.02"/>
        <geom name="leg1_clevis" class="visual" type="sphere" size="0.055" rgba="0.15 0.15 0.17 1"/>
        <geom name="leg1_barrel_tube" class="visual" size="0.045" fromto="0 0 0.08 0 0 0.72"
          rgba="0.12 0.33 0.62 1"/>
        <geom name="leg1_valve" class="visual" type="box" size="0.05 0.04 0.06" pos="0.075 0 0.3"
          rgba="0.75 0.6 0.1 1"/>
        <site name="leg1_transducer_head" class="sensor_site" pos="0 0 0.05"/>
        <site name="leg1_valve_port_cap" class="sensor_site" pos="0.075 0 0.27"/>
        <site name="leg1_valve_port_rod" class="sensor_site" pos="0.075 0 0.33"/>
        <site name="leg1_chamber_port_cap" class="sensor_site" pos="0.045 0 0.1"/>
        <site name="leg1_chamber_port_rod" class="sensor_site" pos="0.045 0 0.7"/>
        <body name="leg1_rod" pos="0 0 1.099">
          <joint name="leg1_slide" class="leg_slide"/>
          <inertial pos="0 0 -0.40" mass="8" diaginertia="1.05 1.05 0.002"/>
          <geom name="leg1_rod_shaft" class="visual" size="0.016" fromto="0 0 0 0 0 -0.95"
            rgba="0.82 0.84 0.86 1"/>
          <geom name="leg1_rod_eye" class="visual" type="sphere" size="0.04" rgba="0.15 0.15 0.17 1"/>
          <site name="leg1_rod_end" size="0.015"/>
          <site name="leg1_transducer_magnet" class="sensor_site" pos="0 0 -0.93"/>
        </body>
      </body>
      <body name="leg2_barrel" pos="1.1818 0.2084 0" zaxis="-0.6676 0.4044 1.1">
        <joint name="leg2_u1" class="u_joint" axis="1 0 0"/>
        <joint name="leg2_u2" class="u_joint" axis="0 1 0"/>
        <inertial pos="0 0 0.35" mass="15" diaginertia="0.69 0.69 0.02"/>
        <geom name="leg2_clevis" class="visual" type="sphere" size="0.055" rgba="0.15 0.15 0.17 1"/>
        <geom name="leg2_barrel_tube" class="visual" size="0.045" fromto="0 0 0.08 0 0 0.72"
          rgba="0.12 0.33 0.62 1"/>
        <geom name="leg2_valve" class="visual" type="box" size="0.05 0.04 0.06" pos="0.075 0 0.3"
          rgba="0.75 0.6 0.1 1"/>
        <site name="leg2_transducer_head" class="sensor_site" pos="0 0 0.05"/>
        <site name="leg2_valve_port_cap" class="sensor_site" pos="0.075 0 0.27"/>
        <site name="leg2_valve_port_rod" class="sensor_site" pos="0.075 0 0.33"/>
        <site name="leg2_chamber_port_cap" class="sensor_site" pos="0.045 0 0.1"/>
        <site name="leg2_chamber_port_rod" class="sensor_site" pos="0.045 0 0.7"/>
        <body name="leg2_rod" pos="0 0 1.099">
          <joint name="leg2_slide" class="leg_slide"/>
          <inertial pos="0 0 -0.40" mass="8" diaginertia="1.05 1.05 0.002"/>
          <geom name="leg2_rod_shaft" class="visual" size="0.016" fromto="0 0 0 0 0 -0.95"
            rgba="0.82 0.84 0.86 1"/>
          <geom name="leg2_rod_eye" class="visual" type="sphere" size="0.04" rgba="0.15 0.15 0.17 1"/>
          <site name="leg2_rod_end" size="0.015"/>
          <site name="leg2_transducer_magnet" class="sensor_site" pos="0 0 -0.93"/>
        </body>
      </body>
      <body name="leg3_barrel" pos="-0.4104 1.1276 0" zaxis="0.684 -0.3758 1.1">
        <joint name="leg3_u1" class="u_joint" axis="1 0 0"/>
        <joint name="leg3_u2" class="u_joint" axis="0 1 0"/>
        <inertial pos="0 0 0.35" mass="15" diaginertia="0.69 0.69 0.02"/>
        <geom name="leg3_clevis" class="visual" type="sphere" size="0.055" rgba="0.15 0.15 0.17 1"/>
        <geom name="leg3_barrel_tube" class="visual" size="0.045" fromto="0 0 0.08 0 0 0.72"
          rgba="0.12 0.33 0.62 1"/>
        <geom name="leg3_valve" class="visual" type="box" size="0.05 0.04 0.06" pos="0.075 0 0.3"
          rgba="0.75 0.6 0.1 1"/>
        <site name="leg3_transducer_head" class="sensor_site" pos="0 0 0.05"/>
        <site name="leg3_valve_port_cap" class="sensor_site" pos="0.075 0 0.27"/>
        <site name="leg3_valve_port_rod" class="sensor_site" pos="0.075 0 0.33"/>
        <site name="leg3_chamber_port_cap" class="sensor_site" pos="0.045 0 0.1"/>
        <site name="leg3_chamber_port_rod" class="sensor_site" pos="0.045 0 0.7"/>
        <body name="leg3_rod" pos="0 0 1.099">
          <joint name="leg3_slide" class="leg_slide"/>
          <inertial pos="0 0 -0.40" mass="8" diaginertia="1.05 1.05 0.002"/>
          <geom name="leg3_rod_shaft" class="visual" size="0.016" fromto="0 0 0 0 0 -0.95"
            rgba="0.82 0.84 0.86 1"/>
          <geom name="leg3_rod_eye" class="visual" type="sphere" size="0.04" rgba="0.15 0.15 0.17 1"/>
          <site name="leg3_rod_end" size="0.015"/>
          <site name="leg3_transducer_magnet" class="sensor_site" pos="0 0 -0.93"/>
        </body>
      </body>
      <body name="leg4_barrel" pos="-0.7713 0.9193 0" zaxis="-0.0165 -0.7804 1.1">
        <joint name="leg4_u1" class="u_joint" axis="1 0 0"/>
        <joint name="leg4_u2" class="u_joint" axis="0 1 0"/>
        <inertial pos="0 0 0.35" mass="15" diaginertia="0.69 0.69 0.02"/>
        <geom name="leg4_clevis" class="visual" type="sphere" size="0.055" rgba="0.15 0.15 0.17 1"/>
        <geom name="leg4_barrel_tube" class="visual" size="0.045" fromto="0 0 0.08 0 0 0.72"
          rgba="0.12 0.33 0.62 1"/>
        <geom name="leg4_valve" class="visual" type="box" size="0.05 0.04 0.06" pos="0.075 0 0.3"
          rgba="0.75 0.6 0.1 1"/>
        <site name="leg4_transducer_head" class="sensor_site" pos="0 0 0.05"/>
        <site name="leg4_valve_port_cap" class="sensor_site" pos="0.075 0 0.27"/>
        <site name="leg4_valve_port_rod" class="sensor_site" pos="0.075 0 0.33"/>
        <site name="leg4_chamber_port_cap" class="sensor_site" pos="0.045 0 0.1"/>
        <site name="leg4_chamber_port_rod" class="sensor_site" pos="0.045 0 0.7"/>
        <body name="leg4_rod" pos="0 0 1.099">
          <joint name="leg4_slide" class="leg_slide"/>
          <inertial pos="0 0 -0.40" mass="8" diaginertia="1.05 1.05 0.002"/>
          <geom name="leg4_rod_shaft" class="visual" size="0.016" fromto="0 0 0 0 0 -0.95"
            rgba="0.82 0.84 0.86 1"/>
          <geom name="leg4_rod_eye" class="visual" type="sphere" size="0.04" rgba="0.15 0.15 0.17 1"/>
          <site name="leg4_rod_end" size="0.015"/>
          <site name="leg4_transducer_magnet" class="sensor_site" pos="0 0 -0.93"/>
        </body>
      </body>
      <body name="leg5_barrel" pos="-0.7713 -0.9193 0" zaxis="-0.0165 0.7804 1.1">
        <joint name="leg5_u1" class="u_joint" axis="1 0 0"/>
        <joint name="leg5_u2" class="u_joint" axis="0 1 0"/>
        <inertial pos="0 0 0.35" mass="15" diaginertia="0.69 0.69 0.02"/>
        <geom name="leg5_clevis" class="visual" type="sphere" size="0.055" rgba="0.15 0.15 0.17 1"/>
        <geom name="leg5_barrel_tube" class="visual" size="0.045" fromto="0 0 0.08 0 0 0.72"
          rgba="0.12 0.33 0.62 1"/>
        <geom name="leg5_valve" class="visual" type="box" size="0.05 0.04 0.06" pos="0.075 0 0.3"
          rgba="0.75 0.6 0.1 1"/>
        <site name="leg5_transducer_head" class="sensor_site" pos="0 0 0.05"/>
        <site name="leg5_valve_port_cap" class="sensor_site" pos="0.075 0 0.27"/>
        <site name="leg5_valve_port_rod" class="sensor_site" pos="0.075 0 0.33"/>
        <site name="leg5_chamber_port_cap" class="sensor_site" pos="0.045 0 0.1"/>
        <site name="leg5_chamber_port_rod" class="sensor_site" pos="0.045 0 0.7"/>
        <body name="leg5_rod" pos="0 0 1.099">
          <joint name="leg5_slide" class="leg_slide"/>
          <inertial pos="0 0 -0.40" mass="8" diaginertia="1.05 1.05 0.002"/>
          <geom name="leg5_rod_shaft" class="visual" size="0.016" fromto="0 0 0 0 0 -0.95"
            rgba="0.82 0.84 0.86 1"/>
          <geom name="leg5_rod_eye" class="visual" type="sphere" size="0.04" rgba="0.15 0.15 0.17 1"/>
          <site name="leg5_rod_end" size="0.015"/>
          <site name="leg5_transducer_magnet" class="sensor_site" pos="0 0 -0.93"/>
        </body>
      </body>
      <body name="leg6_barrel" pos="-0.4104 -1.1276 0" zaxis="0.684 0.3758 1.1">
        <joint name="leg6_u1" class="u_joint" axis="1 0 0"/>
        <joint name="leg6_u2" class="u_joint" axis="0 1 0"/>
        <inertial pos="0 0 0.35" mass="15" diaginertia="0.69 0.69 0.02"/>
        <geom name="leg6_clevis" class="visual" type="sphere" size="0.055" rgba="0.15 0.15 0.17 1"/>
        <geom name="leg6_barrel_tube" class="visual" size="0.045" fromto="0 0 0.08 0 0 0.72"
          rgba="0.12 0.33 0.62 1"/>
        <geom name="leg6_valve" class="visual" type="box" size="0.05 0.04 0.06" pos="0.075 0 0.3"
          rgba="0.75 0.6 0.1 1"/>
        <site name="leg6_transducer_head" class="sensor_site" pos="0 0 0.05"/>
        <site name="leg6_valve_port_cap" class="sensor_site" pos="0.075 0 0.27"/>
        <site name="leg6_valve_port_rod" class="sensor_site" pos="0.075 0 0.33"/>
        <site name="leg6_chamber_port_cap" class="sensor_site" pos="0.045 0 0.1"/>
        <site name="leg6_chamber_port_rod" class="sensor_site" pos="0.045 0 0.7"/>
        <body name="leg6_rod" pos="0 0 1.099">
          <joint name="leg6_slide" class="leg_slide"/>
          <inertial pos="0 0 -0.40" mass="8" diaginertia="1.05 1.05 0.002"/>
          <geom name="leg6_rod_shaft" class="visual" size="0.016" fromto="0 0 0 0 0 -0.95"
            rgba="0.82 0.84 0.86 1"/>
          <geom name="leg6_rod_eye" class="visual" type="sphere" size="0.04" rgba="0.15 0.15 0.17 1"/>
          <site name="leg6_rod_end" size="0.015"/>
          <site name="leg6_transducer_magnet" class="sensor_site" pos="0 0 -0.93"/>
        </body>
      </body>
    </body>

    <!--
      Platform at the neutral pose (this pos/quat is the home pose). Moving mass 1500 kg
      (hydraulics.md 3.2): 300 kg frame + 1200 kg payload, overall CoM 0.30 m above the top-joint
      plane, overall Ixx = Iyy = 285, Izz = 480 kg m^2 about that CoM.
        frame: 300 kg at z = 0.07 m, own inertia 60 60 120 (a flat 1.6 m plate: Izz ~ m r^2 / 2)
        payload: 1200 kg at z = (1500 * 0.30 - 300 * 0.07) / 1200 = 0.3575 m
        parallel axes: 300 (0.30 - 0.07)^2 + 1200 (0.3575 - 0.30)^2 = 15.87 + 3.97 = 19.84
        payload own Ixx = 285 - 19.84 - 60 = 205.16 (205.1625 exactly); Izz = 480 - 120 = 360
        (a uniform 1.342 x 1.342 x 0.502 m block has these; drawn as a 1.34 x 1.34 x 0.515 m box
        resting on the frame).
    -->
    <body name="platform" pos="0 0 1.3" childclass="stewart">
      <freejoint name="platform_free"/>
      <inertial pos="0 0 0.07" mass="300" diaginertia="60 60 120"/>
      <geom name="platform_deck" class="visual" type="cylinder" size="0.95 0.03" pos="0 0 0.07"
        rgba="0.85 0.42 0.10 1"/>
      <geom name="platform_collision" class="collision" type="cylinder" size="0.95 0.03"
        pos="0 0 0.07"/>
      <!-- Top joint centres P [m] (hydraulics.md 3.2, already permuted so that legs cross). -->
      <site name="leg1_top" pos="0.5142 -0.6128 0" size="0.02"/>
      <site name="leg2_top" pos="0.5142 0.6128 0" size="0.02"/>
      <site name="leg3_top" pos="0.2736 0.7518 0" size="0.02"/>
      <site name="leg4_top" pos="-0.7878 0.1389 0" size="0.02"/>
      <site name="leg5_top" pos="-0.7878 -0.1389 0" size="0.02"/>
      <site name="leg6_top" pos="0.2736 -0.7518 0" size="0.02"/>
      <site name="platform_imu" pos="0 0 0.07" size="0.02"/>
      <!-- Motion cueing's reference point (the pilot's head); [cueing] reference_point_m moves it at load. -->
      <site name="cue_reference" pos="0 0 1.0" size="0.02" group="4"/>
      <geom name="leg1_top_bracket" class="visual" type="box" size="0.05 0.05 0.035" pos="0.5142 -0.6128 0.005"
        rgba="0.55 0.27 0.07 1"/>
      <geom name="leg2_top_bracket" class="visual" type="box" size="0.05 0.05 0.035" pos="0.5142 0.6128 0.005"
        rgba="0.55 0.27 0.07 1"/>
      <geom name="leg3_top_bracket" class="visual" type="box" size="0.05 0.05 0.035" pos="0.2736 0.7518 0.005"
        rgba="0.55 0.27 0.07 1"/>
      <geom name="leg4_top_bracket" class="visual" type="box" size="0.05 0.05 0.035" pos="-0.7878 0.1389 0.005"
        rgba="0.55 0.27 0.07 1"/>
      <geom name="leg5_top_bracket" class="visual" type="box" size="0.05 0.05 0.035" pos="-0.7878 -0.1389 0.005"
        rgba="0.55 0.27 0.07 1"/>
      <geom name="leg6_top_bracket" class="visual" type="box" size="0.05 0.05 0.035" pos="0.2736 -0.7518 0.005"
        rgba="0.55 0.27 0.07 1"/>
      <body name="payload" pos="0 0 0.3575">
        <inertial pos="0 0 0" mass="1200" diaginertia="205.1625 205.1625 360"/>
        <geom name="payload_block" class="visual" type="box" size="0.67 0.67 0.2575"
          rgba="0.20 0.62 0.35 1"/>
        <geom name="payload_collision" class="collision" type="box" size="0.67 0.67 0.2575"/>
        <site name="payload_com" size="0.02"/>
      </body>
    </body>
  </worldbody>

  <contact>
    <!-- Platform and payload are one rigid body; never let them touch the base. -->
    <exclude name="platform_base" body1="platform" body2="base"/>
    <exclude name="payload_base" body1="payload" body2="base"/>
  </contact>

  <equality>
    <connect name="leg1_connect" class="stewart" site1="leg1_rod_end" site2="leg1_top"/>
    <connect name="leg2_connect" class="stewart" site1="leg2_rod_end" site2="leg2_top"/>
    <connect name="leg3_connect" class="stewart" site1="leg3_rod_end" site2="leg3_top"/>
    <connect name="leg4_connect" class="stewart" site1="leg4_rod_end" site2="leg4_top"/>
    <connect name="leg5_connect" class="stewart" site1="leg5_rod_end" site2="leg5_top"/>
    <connect name="leg6_connect" class="stewart" site1="leg6_rod_end" site2="leg6_top"/>
  </equality>

  <actuator>
    <motor name="leg1_force" class="leg_force" joint="leg1_slide"/>
    <motor name="leg2_force" class="leg_force" joint="leg2_slide"/>
    <motor name="leg3_force" class="leg_force" joint="leg3_slide"/>
    <motor name="leg4_force" class="leg_force" joint="leg4_slide"/>
    <motor name="leg5_force" class="leg_force" joint="leg5_slide"/>
    <motor name="leg6_force" class="leg_force" joint="leg6_slide"/>
  </actuator>

  <sensor>
    <!-- What the pilot feels: specific force (a - g) and angular rate in the cab (platform) frame. -->
    <accelerometer name="cue_accelerometer" site="cue_reference"/>
    <gyro name="cue_gyro" site="cue_reference"/>
  </sensor>

  <!-- BEGIN home keyframe (scripts/make_home_keyframe.py) -->
  <!-- home: neutral pose, loops closed by inverse kinematics; ctrl = static slide
       forces [N] from the constrained statics (Platform.static_leg_forces). -->
  <keyframe>
    <key name="home"
      qpos="0 0 0.249788018926622 0 0 0.249788018926622 0 0 0.249733346514425 0 0 0.249812963312557 0 0 0.249812963312557 0 0 0.249733346514425 0 0 1.3 1 0 0 0"
      ctrl="3109.330173 3109.330173 3109.66284 3109.547585 3109.547585 3109.66284"/>
  </keyframe>
  <!-- END home keyframe -->
</mujoco>
