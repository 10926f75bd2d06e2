<!--
  hapticsim: a 1-DOF haptic device (the paper's Table 1 Phantom axis) against a virtual wall.

  The handle slides along world x on the joint "slider"; x > 0 is into the wall. The body's mass is
  the device mass m and the joint damping is the device's physical damping b, so MuJoCo itself
  integrates eq. (1), m x'' + b x' = F_h - F_f. hapticsim.model overwrites both with the values of
  a parameter set (including the uncertainty of eq. 4) after compiling.

  The wall is only drawn: its geoms have contype = conaffinity = 0, so MuJoCo computes no contact
  force. The wall force is the sampled, delayed spring-damper coupling that hapticsim.coupling
  computes and applies through the actuator "coupling" (gear -1: a positive command pushes the
  handle out of the wall). The user's force F_h enters through the actuator "hand".

  The model follows hapticsim's device convention (docs/loop.md, "Bring your own device"): the site
  "end_effector" is the handle's face, the <custom> numerics give the wall plane (the point x_w = 0
  and the normal +x, into the wall), "coupling" is the motor of the only joint and "hand" pushes
  the handle along the normal; so passing this file as a device model runs the same loop.

  Coulomb friction (params.coulomb > 0) is not a property of the joint here: the engine locates
  each stick and slip and applies -s f_c to the joint as its applied force (qfrc_applied) over
  the smooth stretches between them (hapticsim/engines/mujoco_friction.py). MuJoCo's own
  frictionloss is set only for the "constraint" form kept to measure against.

  Gravity is off: the slide is horizontal and the paper's model has no gravity term.
  Integrator RK4 at timestep T (set from the parameter set): within one sample period the input is
  constant and the plant's only time constant is m/b ~ 0.45 s, so one RK4 step per period matches
  the exact zero-order-hold solution to round-off (see hapticsim/engines/mujoco.py).
-->
<mujoco model="haptic_slider">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="RK4" gravity="0 0 0">
    <!-- No contacts or constraints exist in this scene; skipping their pipeline stages cuts the
         cost of each RK4 stage by about a quarter without changing the dynamics. -->
    <flag contact="disable" constraint="disable"/>
  </option>

  <custom>
    <numeric name="wall_point" data="0 0 0"/>
    <numeric name="wall_normal" data="1 0 0"/>
  </custom>

  <visual>
    <!-- One small shadow map (the key light's) keeps software (llvmpipe) off-screen renders at
         ~20 ms a frame; MuJoCo's default 4096 map costs ~150 ms there. -->
    <quality shadowsize="1024" offsamples="4"/>
    <global offwidth="1280" offheight="720"/>
    <headlight ambient="0.3 0.3 0.3" diffuse="0.4 0.4 0.4"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.22 0.24 0.27" rgb2="0.18 0.2 0.23"
             width="256" height="256"/>
    <material name="floor_mat" texture="grid" texrepeat="8 8" reflectance="0.1"/>
    <material name="handle_mat" rgba="0.15 0.45 0.85 1"/>
    <material name="wall_mat" rgba="0.85 0.35 0.2 0.35"/>
    <material name="rail_mat" rgba="0.6 0.6 0.6 1"/>
    <material name="marker_mat" rgba="1 1 1 1"/>
  </asset>

  <worldbody>
    <light name="key_light" pos="0.05 -0.3 0.4" dir="-0.1 0.6 -0.8" diffuse="0.8 0.8 0.8"/>
    <light name="fill_light" castshadow="false" pos="-0.2 0.2 0.3" dir="0.5 -0.4 -0.6" diffuse="0.3 0.3 0.3"/>
    <geom name="floor" type="plane" pos="0 0 -0.03" size="0.3 0.3 0.01" material="floor_mat"
          contype="0" conaffinity="0"/>
    <geom name="rail" type="box" pos="-0.05 0 -0.022" size="0.12 0.004 0.004" material="rail_mat"
          contype="0" conaffinity="0"/>

    <!-- The wall surface is the plane x = x_w; the box sits behind it (x > x_w). -->
    <body name="wall" pos="0 0 0">
      <geom name="wall_geom" type="box" pos="0.006 0 0" size="0.006 0.018 0.03"
            material="wall_mat" contype="0" conaffinity="0"/>
    </body>

    <body name="handle" pos="0 0 0">
      <joint name="slider" type="slide" axis="1 0 0" damping="0.022" armature="0"
             frictionloss="0"/>
      <!-- Mass m of Table 1; the inertia only matters for drawing (the joint is a slide). -->
      <inertial pos="0 0 0" mass="0.01" diaginertia="1e-6 1e-6 1e-6"/>
      <site name="end_effector" pos="0 0 0" size="0.002"/>
      <!-- The handle's face is at the body origin, so x is the face's penetration of the wall. -->
      <geom name="handle_geom" type="box" pos="-0.012 0 0" size="0.012 0.012 0.012"
            material="handle_mat" contype="0" conaffinity="0" mass="0"/>
      <geom name="handle_stem" type="cylinder" pos="-0.012 0 -0.016" size="0.003 0.006"
            material="rail_mat" contype="0" conaffinity="0" mass="0"/>
    </body>

    <camera name="side" pos="-0.008 -0.3 0.025" xyaxes="1 0 0 0 0.1 1" fovy="13"/>
    <camera name="top" pos="-0.008 0 0.3" xyaxes="1 0 0 0 1 0" fovy="13"/>
  </worldbody>

  <actuator>
    <!-- ctrl = F_h, the user's force (N), pushing into the wall. -->
    <motor name="hand" joint="slider" gear="1" ctrllimited="false"/>
    <!-- ctrl = F_f, the coupling force (N) held over one sample period; gear -1 so F_f > 0 pushes out. -->
    <motor name="coupling" joint="slider" gear="-1" ctrllimited="false"/>
  </actuator>

  <sensor>
    <jointpos name="handle_position" joint="slider"/>
    <jointvel name="handle_velocity" joint="slider"/>
  </sensor>
</mujoco>
