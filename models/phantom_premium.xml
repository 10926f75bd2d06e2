<!--
  hapticsim: a 3-DOF PHANToM Premium 1.5 against a Cartesian virtual wall (the device convention of
  docs/loop.md, "Bring your own device").

  Sources (each value below says which):
  [C] M. C. Cavusoglu, D. Feygin, "Kinematics and dynamics of PHANToM(TM) model 1.5 haptic
      interface", UC Berkeley ERL Memo M01/15 (2001), the model used in M. C. Cavusoglu,
      D. Feygin, F. Tendick, "A critical study of the mechanical and electrical properties of the
      PHANToM haptic interface and improvements for high-performance control", Presence 11(6),
      2002: link lengths l1, l2, l3 and the identified masses and inertias of links a, c, be, df
      and the base, as transcribed in a public C++ implementation of that model.
  [P] the same public implementation's device constants: capstan transmission ratios, the motor
      rotor inertia and the motors' peak torque.
  Not in those sources: joint damping and friction (0 here: the device's own dissipation is then
  left out, which makes every stability prediction conservative; set them on the joints and the
  tendon "q3" when identified values are at hand), joint limits (the wall runs stay well inside the
  workspace; none are enforced).

  Frame [C]: y up, z towards the user; joint angles q1 (base yaw about y), q2 (upper arm, from the
  horizontal), q3 (forearm, absolute, from the downward vertical). End effector:
  x = sin q1 (l1 cos q2 + l2 sin q3), y = l2 - l2 cos q3 + l1 sin q2,
  z = -l1 + cos q1 (l1 cos q2 + l2 sin q3), the origin the tip at q = 0.
  The parallelogram is a serial chain here: joints "yaw" (q1), "shoulder" (q2) and "elbow"
  (q3 - q2). Motor 3 drives the absolute angle q3, so it acts on the fixed tendon "q3" =
  shoulder + elbow. [C]'s mass matrix is reproduced exactly (tests/test_phantom.py): link a (the
  forearm) as a body; link c (the coupler parallel to the upper arm, its centre of mass l1/2 along
  it and moved by q3 at l3) as its rotational inertia on the upper arm plus a point mass mc/4 at
  2 l3 along the forearm (the same kinetic energy); links be and df (inertias about their pivots)
  as inertias rotating with q2 and q3. [C]'s be and df inertias are not those of a rigid body
  (Ixx > Iyy + Izz), so the excess of Ixx goes to the shoulder's armature and the tendon's.
-->
<mujoco model="phantom_premium">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="RK4" gravity="0 0 0">
    <flag contact="disable" constraint="disable"/>
  </option>

  <custom>
    <!-- A table-like wall through the tip at the contact configuration, pressed downwards. -->
    <numeric name="wall_point" data="0 0.034883815598577575 0.06512701372724614"/>
    <numeric name="wall_normal" data="0 -1 0"/>
  </custom>

  <visual>
    <quality shadowsize="1024" offsamples="4"/>
    <global offwidth="1280" offheight="720"/>
  </visual>

  <asset>
    <material name="arm_mat" rgba="0.2 0.45 0.8 1"/>
    <material name="base_mat" rgba="0.35 0.35 0.38 1"/>
    <material name="wall_mat" rgba="0.85 0.35 0.2 0.35"/>
  </asset>

  <worldbody>
    <light name="key_light" pos="0.3 0.6 0.5" dir="-0.4 -0.8 -0.5" diffuse="0.8 0.8 0.8"/>
    <geom name="table" type="box" pos="0 0.024883815598577575 0.0651" size="0.08 0.01 0.08"
          material="wall_mat" contype="0" conaffinity="0"/>
    <camera name="side" pos="0.6 0.1 -0.07" xyaxes="0 0 -1 0 1 0" fovy="45"/>
    <camera name="top" pos="0 0.7 -0.07" xyaxes="1 0 0 0 0 -1" fovy="45"/>

    <!-- The shoulder pivot [C]: at (0, l2, -l1) = (0, 0.170, -0.215). -->
    <body name="base" pos="0 0.170 -0.215">
      <!-- Armature: the base's yaw inertia Ibaseyy = 11.87e-4 kg m^2 [C] plus the rotor
           1.08e-6 kg m^2 [P] through the capstan ratio 13.3 [P]: 1.08e-6 x 13.3^2. -->
      <joint name="yaw" type="hinge" axis="0 1 0" armature="0.0013780412"/>
      <inertial pos="0 0 0" mass="1e-9" diaginertia="1e-12 1e-12 1e-12"/>
      <geom name="base_geom" type="cylinder" pos="0 -0.05 0" size="0.03 0.05" euler="1.5707963 0 0"
            material="base_mat" contype="0" conaffinity="0" mass="0"/>

      <body name="upper_arm">
        <!-- Armature: the excess of Ibexx = 11.09e-4 over Ibeyy + Ibezz [C] (4.39e-5) plus the
             rotor 1.08e-6 x 11.2^2 [P] (1.354752e-4). -->
        <joint name="shoulder" type="hinge" axis="-1 0 0" armature="0.0001793752"/>
        <!-- be about its pivot [C] (Ixx reduced to Iyy + Izz) plus c about its centre [C]:
             (10.651e-4 + 0.959e-4, 10.06e-4 + 0.959e-4, 0.591e-4 + 0.0051e-4). -->
        <inertial pos="0 0 0" mass="1e-9" diaginertia="0.001161 0.0011019 5.961e-05"/>
        <geom name="upper_arm_geom" type="capsule" fromto="0 0 0 0 0 0.215" size="0.006"
              material="arm_mat" contype="0" conaffinity="0" mass="0"/>

        <!-- The elbow at l1 = 0.215 m [C] along the upper arm. -->
        <body name="forearm" pos="0 0 0.215">
          <joint name="elbow" type="hinge" axis="-1 0 0"/>
          <!-- Link a [C]: ma = 0.0202 kg at l2/2 along the forearm, (Iaxx, Iayy, Iazz) =
               (0.4864e-4, 0.001843e-4, 0.4864e-4) about its centre. -->
          <inertial pos="0 -0.085 0" mass="0.0202" diaginertia="4.864e-05 1.843e-07 4.864e-05"/>
          <geom name="forearm_geom" type="capsule" fromto="0 0 0 0 -0.170 0" size="0.005"
                material="arm_mat" contype="0" conaffinity="0" mass="0"/>
          <site name="end_effector" pos="0 -0.170 0" size="0.004"/>
          <!-- Link c's translation [C]: mc / 4 = 0.0249 / 4 kg at 2 l3 = 2 x 0.0325 m. -->
          <body name="coupler_mass" pos="0 -0.065 0">
            <inertial pos="0 0 0" mass="0.006225" diaginertia="1e-12 1e-12 1e-12"/>
          </body>
          <!-- Link df about its pivot [C], rotating with q3 (Ixx reduced to Iyy + Izz):
               (0.629e-4 + 6.246e-4, 0.629e-4, 6.246e-4). -->
          <body name="drive_df">
            <inertial pos="0 0 0" mass="1e-9" diaginertia="0.0006875 6.29e-05 0.0006246"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <tendon>
    <!-- The absolute forearm angle q3 = shoulder + elbow, which motor 3 drives. Armature: the
         excess of Idfxx = 7.11e-4 over Idfyy + Idfzz [C] (2.35e-5) plus the rotor
         1.08e-6 x 11.2^2 [P]. -->
    <fixed name="q3" armature="0.0001589752">
      <joint joint="shoulder" coef="1"/>
      <joint joint="elbow" coef="1"/>
    </fixed>
  </tendon>

  <actuator>
    <!-- ctrl: motor torque, N m, up to the peak 0.129 N m [P]; gear: the capstan ratios [P]. -->
    <motor name="motor_yaw" joint="yaw" gear="13.3" ctrlrange="-0.129 0.129"/>
    <motor name="motor_shoulder" joint="shoulder" gear="11.2" ctrlrange="-0.129 0.129"/>
    <motor name="motor_forearm" tendon="q3" gear="11.2" ctrlrange="-0.129 0.129"/>
  </actuator>

  <keyframe>
    <!-- The contact configuration: q1 = 0, q2 = 0.1, q3 = 0.4 rad (elbow = q3 - q2). -->
    <key name="contact" qpos="0 0.1 0.3"/>
  </keyframe>
</mujoco>
