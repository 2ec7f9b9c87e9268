<mujoco model="planar_gripper">
  <!--
    Planar two-finger parallel gripper, moving in the world x-z plane (y = 0, gravity -z).

    Interface (other code depends on these names; keep them):
      body     gripper        frame origin = tool-centre point (TCP), midway between the
                              two fingertip centres
      joints   gripper_x      slide along world x  [m]
               gripper_z      slide along world z  [m]
               gripper_theta  hinge about world -y [rad] (counter-clockwise seen from -y)
               finger_left    slide, q = half aperture: left fingertip centre at TCP-local x = -q
               finger_right   slide, q = half aperture: right fingertip centre at TCP-local x = +q
      tendon   aperture       finger_left + finger_right = distance between fingertip centres
      site     tcp            at the gripper body origin
      actuators vx, vz (velocity, m/s), theta (position, rad), aperture (position, m)

    The TCP pose in the world is exactly (qpos[gripper_x], qpos[gripper_z], qpos[gripper_theta]):
    the three joints share the gripper body, slides first, so they act in the world frame, and the
    hinge turns about the body origin. Bodies are placed at the home pose and every joint's `ref`
    equals its value there, so qpos0 (what mj_resetData gives) is that home pose while qpos = 0
    still means "at the world origin": MuJoCo's kinematics uses qpos - ref for both slides and
    hinges.

    Home pose: TCP at (0, 0.3) m, theta = 0, each finger at q = 0.05 m (aperture 0.10 m).
  -->
  <compiler angle="radian" autolimits="true"/>

  <!--
    implicitfast: the servos' velocity feedback (kv) and the joint damping are integrated
    implicitly, so the stiff servos on light bodies below stay stable at 2 ms whatever their
    gains (with Euler a light hinge under a stiff servo can diverge).
    elliptic cone + impratio 10: a held object is kept by friction alone; the elliptic cone and a
    high friction-to-normal impedance ratio make static friction stick. Measured on the lift in
    tests/test_gripper.py (60 g box, 7 N grip): 0.07 mm slip over the 10 cm lift, then creep of
    about 0.07 mm/s while held; with impratio 1 it is 1.2 mm, with a pyramidal cone and
    impratio 1 3.2 mm plus 1.5 mm/s.
    noslip is left to the scene: scene.xml turns it on (it removes this creep and the creep of
    stacked props, at about twice the cost of a step); the gripper alone does not need it.
  -->
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="10"/>

  <default>
    <default class="planar_gripper">
      <!-- Small joint damping only rounds off contact transients; the servos supply the
           real damping through their kv. -->
      <joint damping="0.01"/>
      <default class="visual">
        <geom group="2" contype="0" conaffinity="0" density="0"/>
      </default>
      <default class="collision">
        <!-- Masses come from explicit <inertial> elements, so collision geoms carry none. -->
        <geom group="3" density="0"/>
        <default class="fingertip">
          <!--
            High sliding friction so a pinch holds without a large grip force. priority 1 makes
            a fingertip's friction, condim, solref and solimp win over whatever the touched
            object declares, so the grip does not depend on the scene's materials. condim 3
            is enough in the plane: the contact normal lies along x, so torsional friction (about
            x) would resist an out-of-plane rotation that the objects' joints already forbid.
            solref 0.005 (timeconst 2.5 timesteps, near the 2-timestep minimum MuJoCo allows)
            and solimp 0.95-0.99 over 1 mm keep the sphere-on-face penetration at 0.19 mm under
            a 9.5 N grip (1.9 mm with the default solref/solimp), so the hold does not sink and
            creep (0.07 mm instead of 0.3 mm slip over the test's lift).
          -->
          <geom type="sphere" size="0.008" friction="1.5 0.02 0.001" condim="3"
                solref="0.005 1" solimp="0.95 0.99 0.001 0.5 2" priority="1"/>
        </default>
      </default>
    </default>
  </default>

  <asset>
    <material name="palm_mat" rgba="0.25 0.27 0.30 1"/>
    <material name="finger_mat" rgba="0.75 0.75 0.78 1"/>
    <material name="tip_mat" rgba="0.90 0.45 0.15 1"/>
  </asset>

  <worldbody>
    <!-- Body pos (0, 0, 0.3) is the home TCP; gripper_z has ref 0.3 to match (see above). -->
    <body name="gripper" childclass="planar_gripper" pos="0 0 0.3" gravcomp="1">
      <joint name="gripper_x" type="slide" axis="1 0 0" range="-0.5 0.5"/>
      <joint name="gripper_z" type="slide" axis="0 0 1" range="0 0.6" ref="0.3"/>
      <!--
        theta is limited to [-pi, pi] rather than left unlimited: a position servo cannot wrap an
        angle, so an unlimited hinge would only let it wind up; and the two identical fingers
        make the gripper at theta + pi the same grasp with the fingers swapped, so (-pi, pi]
        reaches every grasp.
      -->
      <joint name="gripper_theta" type="hinge" axis="0 -1 0" range="-3.1416 3.1416"/>
      <site name="tcp" pos="0 0 0" size="0.004" rgba="1 0 0 0.5" group="4"/>
      <!-- Palm: 0.3 kg box, half-size (0.06, 0.015, 0.01), its underside 0.065 m above the TCP. -->
      <inertial pos="0 0 0.075" mass="0.3" diaginertia="3.7e-4 3.7e-4 6.8e-4"/>
      <geom name="palm_visual" class="visual" type="box" size="0.06 0.015 0.01" pos="0 0 0.075"
            material="palm_mat"/>
      <geom name="palm" class="collision" type="box" size="0.06 0.015 0.01" pos="0 0 0.075"/>
      <!-- Wrist stub above the palm, visual only (shows the orientation in videos). -->
      <geom name="wrist_visual" class="visual" type="cylinder" size="0.012 0.02"
            pos="0 0 0.105" material="palm_mat"/>

      <!--
        Each finger body sits at its fingertip centre in the home pose (x = -+0.05); its joint's
        ref is 0.05, so the fingertip centre is at TCP-local x = -+q for every q.
        Range: the fingertips (radius 0.008) must never meet, so q >= r + 0.001 = 0.009; q <= 0.06
        (aperture 0.12 m) keeps the fingers inside the palm's +-0.06 m.
        armature 0.2 kg is the reflected inertia of a geared finger drive. Any acceleration of
        the hand along the closing axis pushes one finger out and the other in; only the
        (soft) symmetry constraint resists that, and the armature divides the load it must
        resist by five: under random commands the fingers then stay within 0.2 mm of each
        other instead of 1.3-1.6 mm.
      -->
      <body name="finger_left" pos="-0.05 0 0" gravcomp="1">
        <joint name="finger_left" type="slide" axis="-1 0 0" range="0.009 0.06" ref="0.05"
               armature="0.2"/>
        <!-- 0.05 kg rod of length 0.065 m: I = m L^2 / 12 about x and y. -->
        <inertial pos="0 0 0.0325" mass="0.05" diaginertia="1.8e-5 1.8e-5 1e-6"/>
        <geom name="finger_left_rod_visual" class="visual" type="capsule" size="0.004"
              fromto="0 0 0 0 0 0.065" material="finger_mat"/>
        <geom name="fingertip_left_visual" class="visual" type="sphere" size="0.008"
              material="tip_mat"/>
        <geom name="finger_left_rod" class="collision" type="capsule" size="0.004"
              fromto="0 0 0 0 0 0.065"/>
        <geom name="fingertip_left" class="fingertip"/>
      </body>
      <body name="finger_right" pos="0.05 0 0" gravcomp="1">
        <joint name="finger_right" type="slide" axis="1 0 0" range="0.009 0.06" ref="0.05"
               armature="0.2"/>
        <inertial pos="0 0 0.0325" mass="0.05" diaginertia="1.8e-5 1.8e-5 1e-6"/>
        <geom name="finger_right_rod_visual" class="visual" type="capsule" size="0.004"
              fromto="0 0 0 0 0 0.065" material="finger_mat"/>
        <geom name="fingertip_right_visual" class="visual" type="sphere" size="0.008"
              material="tip_mat"/>
        <geom name="finger_right_rod" class="collision" type="capsule" size="0.004"
              fromto="0 0 0 0 0 0.065"/>
        <geom name="fingertip_right" class="fingertip"/>
      </body>
    </body>
  </worldbody>

  <contact>
    <!-- Parent-child pairs (palm-finger) are filtered by MuJoCo already; the fingers are
         siblings, so exclude them explicitly (their joint range keeps them apart anyway). -->
    <exclude body1="finger_left" body2="finger_right"/>
  </contact>

  <equality>
    <!-- Fingers move symmetrically: q_right = q_left (both refs are 0.05, so the offsets
         MuJoCo applies cancel). solref 0.004 = 2 timesteps, the stiffest MuJoCo accepts
         (with the default 0.02 the fingers drift 1.2-1.6 mm apart under random commands,
         with 0.004 under 0.2 mm). -->
    <joint name="finger_symmetry" joint1="finger_right" joint2="finger_left"
           polycoef="0 1 0 0 0" solref="0.004 1"/>
  </equality>

  <tendon>
    <!-- A fixed tendon's length is sum(coef * qpos), so this is the aperture in metres. -->
    <fixed name="aperture">
      <joint joint="finger_left" coef="1"/>
      <joint joint="finger_right" coef="1"/>
    </fixed>
  </tendon>

  <actuator>
    <!--
      vx, vz: velocity servos, force = kv (ctrl - qvel). The moving mass is 0.4 kg (its weight is
      cancelled by gravcomp), so kv = 100 N s/m gives a 4 ms velocity time constant; a carried
      0.06 kg box slows a lift by m g / kv = 6 mm/s, and sinks at that rate under a zero command
      (the servo has no integral action). forcerange +-20 N bounds how hard the hand shoves
      clutter, and with it the hand's acceleration (50 m/s^2), which the fingers feel as an
      asymmetric inertial load (see the finger armature above).
    -->
    <velocity name="vx" joint="gripper_x" kv="100" ctrlrange="-0.5 0.5" forcerange="-20 20"/>
    <velocity name="vz" joint="gripper_z" kv="100" ctrlrange="-0.5 0.5" forcerange="-20 20"/>
    <!--
      theta: position servo. The hand's inertia about the TCP is 2.45e-3 kg m^2; kp = 2 N m/rad
      gives a natural frequency of 29 rad/s and kv = 0.15 N m s/rad is slightly above critical
      damping (2 sqrt(kp I) = 0.14), so small steps settle in about 0.2 s without overshoot.
      forcerange +-1 N m caps the angular acceleration at about 400 rad/s^2 for large steps (the
      fingers' inertia would otherwise push them apart asymmetrically while the hand whips round)
      and bounds the torque on anything the fingers hit.
    -->
    <position name="theta" joint="gripper_theta" kp="2" kv="0.15" ctrlrange="-3.1416 3.1416"
              forcerange="-1 1"/>
    <!--
      aperture: position servo on the tendon (ctrl = aperture in m). The tendon's force acts on
      each finger joint with moment arm 1, so the grip (normal) force of each fingertip is
      min(kp (aperture - ctrl), 10 N) = min(200 N/m x aperture error, 10 N): closing on an object
      of width w with ctrl <= w + 2 r - 0.05 m grips it with the full 10 N. The tendon's effective
      mass is (0.05 + 0.2) / 2 = 0.125 kg (two fingers plus armature, tied by the symmetry
      constraint), so kp = 200 gives 40 rad/s and kv = 10 is near critical damping
      (2 sqrt(kp m) = 10).
    -->
    <position name="aperture" tendon="aperture" kp="200" kv="10" ctrlrange="0.018 0.12"
              forcerange="-10 10"/>
  </actuator>
</mujoco>
