<mujoco model="spatial_gripper scene">
  <!--
    The free-floating spatial gripper above a table, with lights, a viewing camera and the depth
    cameras of the sensing stage. No objects: scene code loads this file with
    mujoco.MjSpec.from_file, adds object bodies (each with a free joint) to the worldbody and
    compiles, then writes the settled state into the `home` keyframe.

    The table top is the plane z = 0 (world frame, z up); the clutter stands on it inside
    x in [-0.25, 0.25], y in [-0.18, 0.18] m. Geom groups: 0 objects, 1 table and floor,
    2-3 the gripper (visual, collision). The depth cameras render groups 0 and 1 only, so the
    gripper is invisible to the sensor; the table is segmented out afterwards as a known support.
  -->
  <include file="gripper.xml"/>

  <!--
    noslip: a post-pass that removes the creep of soft friction (elliptic cones). Measured on
    mujoco 4.1.0 (tests/test_spatial_gripper.py): a 60 g box on a 20 degree incline creeps at
    0.09 mm/s without it and stands still with it (1e-4 mm/s for condim 3, 1e-8 mm/s for
    condim 4 and 6; mujoco 4.0.1 left condim 4 and 6 soft). It makes a step about 1.5 times
    as long (59 to 88 us with a pinched box); the pinch itself holds without it (0.22 mm of
    slip over the test's 20 cm carry, 0.20 mm with it).
  -->
  <option noslip_iterations="4"/>

  <statistic center="0 0 0.1" extent="0.6"/>

  <visual>
    <!-- Offscreen frames up to 1280x960 (the default framebuffer is 640x480). -->
    <global offwidth="1280" offheight="960" azimuth="120" elevation="-30"/>
    <headlight diffuse="0.5 0.5 0.5" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <quality shadowsize="4096" offsamples="4"/>
    <!-- The depth cameras' clipping planes, as fractions of the extent (0.6 m): 0.03 m to 3 m. -->
    <map znear="0.05" zfar="5"/>
    <rgba haze="0.15 0.25 0.35 1"/>
  </visual>

  <asset>
    <texture name="skybox" type="skybox" builtin="flat" rgb1="0.92 0.93 0.95" rgb2="0.92 0.93 0.95"
             width="32" height="32"/>
    <texture name="groundplane" type="2d" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4"
             rgb2="0.1 0.2 0.3" markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="5 5"
              reflectance="0.0"/>
    <material name="table_mat" rgba="0.55 0.45 0.35 1"/>
  </asset>

  <worldbody>
    <light name="key" pos="0.3 -0.6 1.5" dir="-0.2 0.4 -1" directional="true" diffuse="0.6 0.6 0.6"/>
    <light name="fill" pos="-0.6 0.4 1.0" dir="0.5 -0.3 -0.8" diffuse="0.3 0.3 0.3"
           castshadow="false"/>
    <geom name="floor" type="plane" pos="0 0 -0.75" size="0 0 0.05" material="groundplane"
          group="1"/>
    <!--
      Table: a 0.8 x 0.6 m top, 4 cm thick, its upper face at z = 0. condim 6 (a contact takes
      the larger condim of its two geoms): with sliding friction alone a cylinder standing on
      the top rocks on its rim at 1-6 mm/s forever (measured with MuJoCo's default contact
      settings, as users' objects have them); torsional and rolling friction still it.
    -->
    <geom name="table" type="box" pos="0 0 -0.02" size="0.4 0.3 0.02" material="table_mat"
          group="1" friction="0.8 0.02 0.001" condim="6"/>

    <!-- For figures: the clutter from the front right and above, aimed at (0, 0, 0.03) m; fovy 45
         degrees at 0.64 m frames the workspace (0.5 x 0.36 m) with the gripper's home above. -->
    <camera name="overview" pos="0.28 -0.42 0.38" xyaxes="0.8321 0.5547 0 -0.3161 0.4741 0.8218"
            fovy="45"/>
    <!--
      Depth cameras: one above and four around at 45 degrees of elevation, each aimed at
      (0, 0, 0.04) m, so every side of an object that stands clear of its neighbours is seen by
      at least one camera (a pinch needs both faces). fovy 50 degrees at 0.7-0.75 m covers the
      workspace with 0.1 m to spare. The top camera sits 5 cm off the vertical so that its
      xyaxes stay well defined.
    -->
    <camera name="depth_top" pos="0 -0.05 0.75" xyaxes="1 0 0 0 0.9975 0.0702" fovy="50"/>
    <camera name="depth_front" pos="0 -0.55 0.45" xyaxes="1 0 0 0 0.5977 0.8017" fovy="50"/>
    <camera name="depth_back" pos="0 0.55 0.45" xyaxes="-1 0 0 0 -0.5977 0.8017" fovy="50"/>
    <camera name="depth_left" pos="-0.55 0 0.45" xyaxes="0 -1 0 0.5977 0 0.8017" fovy="50"/>
    <camera name="depth_right" pos="0.55 0 0.45" xyaxes="0 1 0 -0.5977 0 0.8017" fovy="50"/>
  </worldbody>
</mujoco>
