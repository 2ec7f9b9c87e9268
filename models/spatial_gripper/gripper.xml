<mujoco model="spatial_gripper">
  <!--
    Free-floating parallel-jaw gripper in SE(3) (world frame, z up, gravity -z).

    Interface (other code depends on these names; keep them):
      body     gripper_target  mocap body: the commanded TCP pose (moved by the Python side)
      body     gripper         free body; frame origin = tool-centre point (TCP), midway between
                               the two pads' inner faces, at the pads' centre height
      joint    gripper_free    its free joint: qpos = TCP pose (x, y, z, qw, qx, qy, qz)
      joints   finger_left     slide, q = half aperture: left pad's inner face at TCP-local x = -q
               finger_right    slide, q = half aperture: right pad's inner face at TCP-local x = +q
      geoms    palm            collision box above the TCP
               pad_left, pad_right   flat collision boxes, 2 cm x 2 cm faces toward the TCP
      site     tcp             at the gripper body origin
      tendon   aperture        finger_left + finger_right = distance between the pads' inner
                               faces, i.e. the width of the object that fits between the pads
      equality gripper_weld    welds gripper to gripper_target
      actuator aperture        position servo on the tendon (ctrl = aperture in m), force-bounded
      custom   spatial_gripper/*  the control-law constants of the Python side (see below)

    Frame: at the identity rotation the fingers point down (-z) and close along x, so the planar
    gripper is this gripper's special case in the x-z plane (theta about -y).

    Why a mocap body and a weld rather than six joints with servos:
      - the free joint has a quaternion: no gimbal lock, every orientation of SE(3) reachable,
        no joint limits to wind up against (three hinges in series lock when two align);
      - the weld is a soft constraint: its solref/solimp make it a stiff, damped spring from the
        target to the TCP, so the command is a pose target the Python side moves (position by
        v * dt per control step, orientation turned toward its target at a bounded rate), and
        the force the hand can exert on what it touches is bounded by the spring times how
        far the target may lead the TCP (a lead limit on the Python side, spatial_gripper/lead_*
        and max_lead_rad below);
      - gravcomp on every gripper body cancels the hand's weight, so the weld holds the TCP at
        its target without a steady sag and moves it with zero steady velocity error.

    Home pose (keyframe `home`): TCP at (0, 0, 0.3) m, identity rotation, fingers open
    (aperture 0.095 m).
  -->
  <compiler angle="radian" autolimits="true"/>

  <!--
    implicitfast: the aperture servo's kv is integrated implicitly, stable at 2 ms on the light
    fingers. elliptic cone + impratio 10: a held object is kept by friction alone, and a high
    friction-to-normal impedance ratio makes static friction stick. noslip (which removes the
    remaining creep) is left to the scene, as for the planar gripper.
  -->
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="10"/>

  <custom>
    <!--
      Constants of the command law in mjassist.hands.spatial (SpatialGripperIndex.command).
      max_speed_mps: the TCP's top speed; 0.25 m/s, above the keypad's 0.1 m/s, so that an
        assistant may add motion on top of the user's (the experiments still cap every mode at 0.1).
      max_angular_speed_radps: the rate at which the orientation target is approached, 2 rad/s
        (a fingertip 6 cm from the TCP moves at 0.12 m/s, like the hand).
      lead_margin_m + lead_per_speed_s * |v|: how far the mocap target may run ahead of the TCP
        when commanded at speed |v|. The weld lags a target moving at v by b / k * v = 0.04 s * v
        (see the weld), so the target may lead by that lag plus a 3 mm margin for transients
        (4 mm + 3 mm at 0.1 m/s). A hand blocked by the table thus presses with the weld's
        1.6-1.8 kN/m times that lead, measured: 5.3 N with no command, 12 N pushed at 0.1 m/s,
        23 N at 0.25 m/s, never more however long the push lasts.
      max_lead_rad: the same bound for the orientation, 0.12 rad (0.07 rad of lag at 2 rad/s
        plus a margin): at most 4.7 N m/rad x 0.12 rad = 0.56 N m on a blocked hand.
    -->
    <numeric name="spatial_gripper/max_speed_mps" data="0.25"/>
    <numeric name="spatial_gripper/max_angular_speed_radps" data="2"/>
    <numeric name="spatial_gripper/lead_margin_m" data="0.003"/>
    <numeric name="spatial_gripper/lead_per_speed_s" data="0.04"/>
    <numeric name="spatial_gripper/max_lead_rad" data="0.12"/>
  </custom>

  <default>
    <default class="spatial_gripper">
      <!-- Small joint damping only rounds off contact transients; the servo's kv supplies the
           real damping. -->
      <joint damping="0.01"/>
      <default class="visual">
        <geom group="2" contype="0" conaffinity="0" density="0"/>
      </default>
      <default class="collision">
        <!-- Masses come from explicit <inertial> elements, so collision geoms carry none. -->
        <geom group="3" density="0"/>
        <default class="pad">
          <!--
            Flat pads: a box face against an object's face gives MuJoCo several contact points
            spread over the pad, so a pinch resists torsion about the closing axis by their
            spread as well as by torsional friction.
            priority 1 makes the pad's friction, condim, solref and solimp win over whatever the
            touched object declares, so the grip does not depend on the scene's materials.
            condim 4 adds torsional friction (about the contact normal, the closing axis: a held
            object turning in the pinch); rolling friction (condim 6) is left out because a
            rotation of a pinched object about any other axis slides both contacts, which
            sliding friction already resists. friction: sliding 1.0 (rubber-like pads),
            torsional 5 mm (about mu times the mean radius of a contact patch 1.3 cm across on
            the 2 cm pad). solref 0.005 (2.5 timesteps, near MuJoCo's minimum) and solimp
            0.95-0.99 over 1 mm keep the penetration under the 10 N grip small, so the hold
            does not sink and creep (as on the planar fingertips).
          -->
          <geom type="box" size="0.003 0.01 0.01" friction="1 0.005 0.0001" condim="4"
                solref="0.005 1" solimp="0.95 0.99 0.001 0.5 2" priority="1"/>
        </default>
      </default>
    </default>
  </default>

  <asset>
    <material name="spatial_palm_mat" rgba="0.25 0.27 0.30 1"/>
    <material name="spatial_finger_mat" rgba="0.75 0.75 0.78 1"/>
    <material name="spatial_pad_mat" rgba="0.90 0.45 0.15 1"/>
  </asset>

  <worldbody>
    <!-- The commanded TCP pose. No geoms (it touches nothing); the site shows it when group 4
         is displayed. -->
    <body name="gripper_target" mocap="true" pos="0 0 0.3">
      <site name="gripper_target" size="0.005" rgba="0 0.8 0.2 0.5" group="4"/>
    </body>

    <body name="gripper" childclass="spatial_gripper" pos="0 0 0.3" gravcomp="1">
      <freejoint name="gripper_free"/>
      <site name="tcp" pos="0 0 0" size="0.004" rgba="1 0 0 0.5" group="4"/>
      <!-- Palm: 0.3 kg box, half-size (0.06, 0.025, 0.015), centre 0.06 m above the TCP (its
           underside at 0.045 m, so the fingers reach 5.5 cm below it). I = m (b^2 + c^2) / 3
           with half sizes a, b, c. -->
      <inertial pos="0 0 0.06" mass="0.3" diaginertia="8.5e-5 3.8e-4 4.2e-4"/>
      <geom name="palm_visual" class="visual" type="box" size="0.06 0.025 0.015" pos="0 0 0.06"
            material="spatial_palm_mat"/>
      <geom name="palm" class="collision" type="box" size="0.06 0.025 0.015" pos="0 0 0.06"/>
      <!-- Wrist flange above the palm, visual only (shows the orientation in videos), like the
           planar gripper's wrist stub. -->
      <geom name="wrist_visual" class="visual" type="cylinder" size="0.02 0.015" pos="0 0 0.09"
            material="spatial_palm_mat"/>

      <!--
        Each finger body's origin is its pad's inner face centre, placed at the home pose
        (x = -+0.0475); the joint's ref is 0.0475, so the inner face sits at TCP-local x = -+q
        for every q. Range [0, 0.0475]: at 0 the pads meet (aperture 0), at 0.0475 the aperture
        is 0.095 m, and the finger's outer side (0.0545 m) stays inside the palm's +-0.06 m.
        armature 0.2 kg is the reflected inertia of a geared finger drive. Any acceleration of
        the hand along the closing axis pushes one finger out and the other in; only the soft
        symmetry constraint resists that, and the armature divides the load it must resist
        (as on the planar gripper, where it cut the asymmetry from 1.5 mm to 0.2 mm).
      -->
      <body name="finger_left" pos="-0.0475 0 0" gravcomp="1">
        <joint name="finger_left" type="slide" axis="-1 0 0" range="0 0.0475" ref="0.0475"
               armature="0.2"/>
        <!-- 0.04 kg: pad and link, about a 8 x 20 x 55 mm box. -->
        <inertial pos="-0.004 0 0.015" mass="0.04" diaginertia="1.1e-5 1.0e-5 1.6e-6"/>
        <!-- Link from the pad's top (z = 0.01) to the palm's underside (z = 0.045), set 1 mm
             back from the pad's face so that only the pad touches a pinched object. -->
        <geom name="finger_left_link_visual" class="visual" type="box" size="0.003 0.008 0.0175"
              pos="-0.004 0 0.0275" material="spatial_finger_mat"/>
        <geom name="pad_left_visual" class="visual" type="box" size="0.003 0.01 0.01"
              pos="-0.003 0 0" material="spatial_pad_mat"/>
        <geom name="finger_left_link" class="collision" type="box" size="0.003 0.008 0.0175"
              pos="-0.004 0 0.0275"/>
        <geom name="pad_left" class="pad" pos="-0.003 0 0"/>
      </body>
      <body name="finger_right" pos="0.0475 0 0" gravcomp="1">
        <joint name="finger_right" type="slide" axis="1 0 0" range="0 0.0475" ref="0.0475"
               armature="0.2"/>
        <inertial pos="0.004 0 0.015" mass="0.04" diaginertia="1.1e-5 1.0e-5 1.6e-6"/>
        <geom name="finger_right_link_visual" class="visual" type="box" size="0.003 0.008 0.0175"
              pos="0.004 0 0.0275" material="spatial_finger_mat"/>
        <geom name="pad_right_visual" class="visual" type="box" size="0.003 0.01 0.01"
              pos="0.003 0 0" material="spatial_pad_mat"/>
        <geom name="finger_right_link" class="collision" type="box" size="0.003 0.008 0.0175"
              pos="0.004 0 0.0275"/>
        <geom name="pad_right" class="pad" pos="0.003 0 0"/>
      </body>
    </body>
  </worldbody>

  <contact>
    <!-- Parent-child pairs (palm-finger) are filtered by MuJoCo already; the fingers are
         siblings, so exclude them explicitly (their joint range keeps them apart anyway). -->
    <exclude body1="finger_left" body2="finger_right"/>
  </contact>

  <equality>
    <!--
      The weld: the TCP frame (relpose identity: body2's origin and axes) is pulled onto the
      mocap frame. solimp 0.5 0.5 fixes the impedance at d = 0.5 (no sigmoid), and solref
      0.02 1 (critically damped) gives MuJoCo's reference acceleration -b v - k r with
      k = d / (dmax^2 0.02^2) = 5e3 /s^2 and b = 2 / (dmax 0.02) = 200 /s, so:
        - a target moving at constant v is followed at velocity v with a constant lag
          b / k * v = 0.04 s * v (4 mm at 0.1 m/s): the velocity error vanishes;
        - the static stiffness is m k d / (1 - d), 1.9 kN/m for the hand's 0.38 kg (1.8 kN/m
          measured, 1.6-1.8 with the table's compliance in series): a carried 60 g box sags
          the TCP by 0.3 mm, and a
          target held 7 mm past an obstacle presses with about 12 N. With MuJoCo's default
          solimp (d = 0.95) it would be 19 times stiffer, and a lead limit long enough for
          the lag would bound nothing useful.
      torquescale 3 weights the orientation rows against the position rows (measured at the
      TCP, 5 cm below the centre of mass); the rotational stiffness grows as its square:
      4.7 N m/rad, about the position stiffness times (5 cm)^2, so a push on the palm turns the
      hand about as much as it moves it. With 1 it is 0.52 N m/rad: a 1 N push at the TCP
      tilts the hand by 6.5 degrees (0.7 with 3), and a 30 degree turn rings (3 degrees of
      overshoot, 0.9 s to settle within 0.1 degree; 0.3 s with 3).
    -->
    <weld name="gripper_weld" body1="gripper_target" body2="gripper" relpose="0 0 0 1 0 0 0"
          solref="0.02 1" solimp="0.5 0.5 0.001 0.5 2" torquescale="3"/>
    <!-- Fingers move symmetrically: q_right = q_left (both refs are 0.0475, so the offsets
         MuJoCo applies cancel). solref 0.004 = 2 timesteps, the stiffest MuJoCo accepts. -->
    <joint name="fingers_symmetric" joint1="finger_right" joint2="finger_left"
           polycoef="0 1 0 0 0" solref="0.004 1"/>
  </equality>

  <tendon>
    <!-- A fixed tendon's length is sum(coef * qpos): the pads' inner-face distance, m. -->
    <fixed name="aperture">
      <joint joint="finger_left" coef="1"/>
      <joint joint="finger_right" coef="1"/>
    </fixed>
  </tendon>

  <actuator>
    <!--
      aperture: position servo on the tendon, ctrl = the pads' inner-face distance in m (the
      width of object that fits between them). Its force acts on each finger joint with moment
      arm 1, so each pad presses with min(kp x (aperture - ctrl), 10 N): commanding
      width - 0.01 m grips an object of that width with the full 10 N (17 times the weight of a
      60 g box, held by sliding friction 1.0 on two pads). The tendon's effective mass is
      (0.04 + 0.2) / 2 = 0.12 kg (two fingers plus armature, tied by the symmetry constraint),
      so kp = 1000 N/m gives 91 rad/s and kv = 24 N s/m is slightly above critical damping
      (2 sqrt(kp m) = 22).
    -->
    <position name="aperture" tendon="aperture" kp="1000" kv="24" ctrlrange="0 0.095"
              forcerange="-10 10"/>
  </actuator>

  <keyframe>
    <!-- Only the gripper's own state: scene code adds free-joint objects after the gripper and
         MuJoCo pads a short keyframe with qpos0, so the objects keep their bodies' poses. -->
    <key name="home" qpos="0 0 0.3 1 0 0 0 0.0475 0.0475" ctrl="0.095" mpos="0 0 0.3"
         mquat="1 0 0 0"/>
  </keyframe>
</mujoco>
