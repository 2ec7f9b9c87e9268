<mujoco model="planar_gripper scene">
  <!--
    The planar gripper above a floor, with the camera and the range scanner's viewpoints.
    No objects: scene code loads this file with mujoco.MjSpec.from_file, adds object bodies
    (slide x, slide z, hinge 0 -1 0) to the worldbody and compiles. Doing so makes the `home`
    keyframe below too short for the new qpos; that code deletes or rebuilds the keyframe.
  -->
  <include file="gripper.xml"/>

  <!--
    noslip: a post-pass that removes the creep of soft friction. Without it, props stacked or
    leaning in clutter creep at 0.1-2 mm/s and never come to rest (measured over 20 seeds); it
    costs about twice the step time. It leaves condim 4 and 6 contacts soft, so props use condim 3.
  -->
  <option noslip_iterations="4" sleep_tolerance="5e-4">
    <!--
      Sleeping (MuJoCo's island sleep): a prop slower than sleep_tolerance (the scene's own "at
      rest", physics.SETTLE_VEL_TOL) for a few steps is frozen until an awake body - the gripper,
      or a prop it pushed - touches it. Clutter at rest then costs almost nothing per step: trials
      run about twice as fast. The gripper's tree is actuated, so it never sleeps. Settling and
      the restart check run with sleep off (physics.full_dynamics), so a scene is proven at rest
      under full dynamics before anything may sleep in it.
    -->
    <flag sleep="enable"/>
  </option>

  <statistic center="0 0 0.2" extent="0.6"/>

  <visual>
    <!-- Offscreen frames up to 1280x960 (the default framebuffer is 640x480). -->
    <global offwidth="1280" offheight="960" azimuth="90" elevation="-10"/>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <quality shadowsize="4096" offsamples="4"/>
    <rgba haze="0.15 0.25 0.35 1"/>
  </visual>

  <asset>
    <texture name="skybox" type="skybox" builtin="flat" rgb1="0.92 0.93 0.95" rgb2="0.92 0.93 0.95"
             width="32" height="32"/>
    <texture name="groundplane" type="2d" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4"
             rgb2="0.1 0.2 0.3" markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="5 5"
              reflectance="0.0"/>
    <material name="scanner_mat" rgba="0.1 0.8 0.2 0.5"/>
  </asset>

  <worldbody>
    <light name="key" pos="0 -0.8 1.5" dir="0 0.5 -1" directional="true" diffuse="0.6 0.6 0.6"/>
    <light name="fill" pos="0.5 -1 0.8" dir="-0.4 1 -0.6" diffuse="0.3 0.3 0.3"
           castshadow="false"/>
    <!-- Plane with its top at z = 0; size 0 0 renders it infinite, 0.05 is the grid spacing. -->
    <geom name="floor" type="plane" size="0 0 0.05" material="groundplane" group="1"/>
    <!--
      Looks along +y at the x-z plane from 0.8 m, level, so the plane is seen face-on. fovy 40
      degrees sees +-0.29 m vertically, z in [-0.12, 0.46] m; at 4:3, x in [-0.39, 0.39] m: the
      workspace (x in [-0.3, 0.3]) and the gripper's home (z = 0.3) are in view.
    -->
    <camera name="front" pos="0 -0.8 0.17" xyaxes="1 0 0 0 0 1" fovy="40"/>
    <!-- Closer and lower: the clutter only (x in [-0.29, 0.29], z in [-0.12, 0.32] m at 4:3),
         for figures of what was sensed and generated. -->
    <camera name="workspace" pos="0 -0.6 0.1" xyaxes="1 0 0 0 0 1" fovy="40"/>
    <!--
      The range scanner's viewpoints (group 4: hidden unless asked for): one overhead, two high
      to the sides and two low to the sides, so that both side faces of an object that stands
      clear of its neighbours are seen (a pinch needs both). With the first three alone, 17 of
      100 objects in 10-object clutter had both opposite faces sensed; with all seven, 35.
    -->
    <site name="scanner_top" pos="0 0 0.6" size="0.01" material="scanner_mat" group="4"/>
    <site name="scanner_left" pos="-0.45 0 0.3" size="0.01" material="scanner_mat" group="4"/>
    <site name="scanner_right" pos="0.45 0 0.3" size="0.01" material="scanner_mat" group="4"/>
    <site name="scanner_low_left" pos="-0.5 0 0.12" size="0.01" material="scanner_mat" group="4"/>
    <site name="scanner_low_right" pos="0.5 0 0.12" size="0.01" material="scanner_mat" group="4"/>
    <site name="scanner_high_left" pos="-0.25 0 0.5" size="0.01" material="scanner_mat" group="4"/>
    <site name="scanner_high_right" pos="0.25 0 0.5" size="0.01" material="scanner_mat" group="4"/>
  </worldbody>

  <keyframe>
    <!-- qpos: gripper_x, gripper_z, gripper_theta, finger_left, finger_right.
         ctrl: vx, vz, theta, aperture. -->
    <key name="home" qpos="0 0.3 0 0.05 0.05" ctrl="0 0 0 0.10"/>
  </keyframe>
</mujoco>
