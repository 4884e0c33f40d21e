<!--
  Mobile 3D-printing construction robot (paper sections 2.3 and 4.1):
  omnidirectional platform 2.4 m x 1.4 m, two P+F R2000-like 2D lidars on diagonal corners,
  an IMU, and a 6-axis KUKA KR 90 R3100-like arm carrying a print nozzle.

  Frames: REP-103 (x forward, y left, z up), metres, radians, kg.
  Base frame origin = platform centre on the floor (z = 0).
  Every number is tagged "datasheet" or "assumption"; see README.md for the full table.

  Collision bits used by the whole project:
    robot collision geoms  contype=2 conaffinity=4  (hit walls/reflectors, never floor or self)
    printed walls/reflect. contype=4 conaffinity=2
    floor                  contype=1 conaffinity=1
-->
<mujoco model="construction_robot">
  <compiler angle="radian" autolimits="true"/>

  <!-- timestep 2 ms and implicitfast: assumption (implicitfast recommended for velocity actuators) -->
  <option timestep="0.002" integrator="implicitfast"/>

  <!-- joint user[0] = datasheet maximum joint speed in rad/s (0 for the base DOFs) -->
  <size nuser_jnt="1"/>

  <default>
    <default class="construction_robot">
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2"/>
      </default>
      <default class="collision">
        <geom contype="2" conaffinity="4" group="3" rgba="0.8 0.3 0.3 0.5"/>
      </default>
      <default class="arm">
        <!-- armature = reflected motor/gearbox inertia: assumption -->
        <joint type="hinge" armature="5" damping="0"/>
        <default class="arm_main">
          <joint armature="40"/>
        </default>
        <default class="arm_wrist">
          <joint armature="5"/>
        </default>
      </default>
    </default>
  </default>

  <asset>
    <material name="kuka_orange" rgba="0.96 0.45 0.05 1"/>
    <material name="kuka_black" rgba="0.12 0.12 0.12 1"/>
    <material name="chassis_grey" rgba="0.55 0.58 0.62 1"/>
    <material name="deck_dark" rgba="0.30 0.32 0.35 1"/>
    <material name="wheel_black" rgba="0.08 0.08 0.08 1"/>
    <material name="leg_yellow" rgba="0.90 0.75 0.10 1"/>
    <material name="scanner_yellow" rgba="0.95 0.80 0.10 1"/>
    <material name="nozzle_steel" rgba="0.75 0.75 0.78 1"/>
  </asset>

  <worldbody>
    <body name="base_link" childclass="construction_robot">
      <!-- World-frame planar DOFs, IN THIS ORDER (slide x, slide y, hinge yaw): see notes section 2.
           Commanded velocities are therefore world-frame; rotate a body twist by yaw first. -->
      <joint name="base_x_joint" type="slide" axis="1 0 0" user="0"/>
      <joint name="base_y_joint" type="slide" axis="0 1 0" user="0"/>
      <joint name="base_yaw_joint" type="hinge" axis="0 0 1" user="0"/>

      <!-- Platform mass 2000 kg (assumption), inertia of a solid 2.4 x 1.4 x 0.45 m box,
           COM at mid-height of the chassis (z = 0.375): Ixx = m/12 (1.4^2 + 0.45^2) etc. -->
      <inertial pos="0 0 0.375" mass="2000" diaginertia="360.4 993.8 1286.7"/>

      <!-- Deck plate: full 2.4 x 1.4 m footprint (paper 4.1), top at z = 0.60 (assumption). -->
      <geom name="chassis_deck_visual" class="visual" type="box" size="1.2 0.7 0.025"
            pos="0 0 0.575" material="deck_dark"/>
      <geom name="chassis_deck" class="collision" type="box" size="1.2 0.7 0.025" pos="0 0 0.575"/>
      <!-- Lower chassis body z = 0.15..0.55 (spans the 0.40 m scan plane: self-occlusion is wanted).
           Two overlapping boxes leave a 0.15 x 0.15 m pocket under each deck corner for the scanners,
           and stay 0.03 m inside the footprint edges so edge-parallel beams do not graze a face. -->
      <geom name="chassis_body_long_visual" class="visual" type="box" size="1.17 0.55 0.2"
            pos="0 0 0.35" material="chassis_grey"/>
      <geom name="chassis_body_long" class="collision" type="box" size="1.17 0.55 0.2"
            pos="0 0 0.35"/>
      <geom name="chassis_body_wide_visual" class="visual" type="box" size="1.05 0.67 0.2"
            pos="0 0 0.35" material="chassis_grey"/>
      <geom name="chassis_body_wide" class="collision" type="box" size="1.05 0.67 0.2"
            pos="0 0 0.35"/>

      <!-- Four omni/mecanum wheels, visual only (wheel slip is not modelled): r = 0.15 m,
           width 0.15 m (assumption). They never touch the floor in the simulation. -->
      <geom name="wheel_front_left" class="visual" type="cylinder" size="0.15 0.075"
            pos="0.8 0.55 0.15" zaxis="0 1 0" material="wheel_black"/>
      <geom name="wheel_front_right" class="visual" type="cylinder" size="0.15 0.075"
            pos="0.8 -0.55 0.15" zaxis="0 1 0" material="wheel_black"/>
      <geom name="wheel_rear_left" class="visual" type="cylinder" size="0.15 0.075"
            pos="-0.8 0.55 0.15" zaxis="0 1 0" material="wheel_black"/>
      <geom name="wheel_rear_right" class="visual" type="cylinder" size="0.15 0.075"
            pos="-0.8 -0.55 0.15" zaxis="0 1 0" material="wheel_black"/>

      <!-- Four support legs (paper 2.3.1), inset 0.2 m from the corners, shown retracted
           (pads 0.02 m above the floor), visual only (assumption). -->
      <geom name="leg_front_left" class="visual" type="cylinder" size="0.06 0.24"
            pos="1.0 0.45 0.28" material="leg_yellow"/>
      <geom name="leg_front_right" class="visual" type="cylinder" size="0.06 0.24"
            pos="1.0 -0.45 0.28" material="leg_yellow"/>
      <geom name="leg_rear_left" class="visual" type="cylinder" size="0.06 0.24"
            pos="-1.0 0.45 0.28" material="leg_yellow"/>
      <geom name="leg_rear_right" class="visual" type="cylinder" size="0.06 0.24"
            pos="-1.0 -0.45 0.28" material="leg_yellow"/>
      <geom name="leg_pad_front_left" class="visual" type="cylinder" size="0.12 0.01"
            pos="1.0 0.45 0.03" material="leg_yellow"/>
      <geom name="leg_pad_front_right" class="visual" type="cylinder" size="0.12 0.01"
            pos="1.0 -0.45 0.03" material="leg_yellow"/>
      <geom name="leg_pad_rear_left" class="visual" type="cylinder" size="0.12 0.01"
            pos="-1.0 0.45 0.03" material="leg_yellow"/>
      <geom name="leg_pad_rear_right" class="visual" type="cylinder" size="0.12 0.01"
            pos="-1.0 -0.45 0.03" material="leg_yellow"/>

      <!-- IMU at the platform centre on the deck (assumption). -->
      <site name="imu_site" pos="0 0 0.6" size="0.03" rgba="0.1 0.8 0.1 1" group="4"/>

      <!-- Scanners: optical centre = body origin, z = 0.40 m (assumption). Another module moves
           these bodies through MjSpec, so the position lives in the body pos, not in the site.
           Housing: cylinder r = 0.08 m, 0.10 m tall (assumption, R2000-like; drawing not found).
           Mass 1.2 kg (assumption). The housing is the ONLY geom of the scanner body, so a ray
           cast with bodyexclude = scanner body does not see its own housing. -->
      <body name="scanner_front_left" pos="1.2 0.7 0.4">
        <inertial pos="0 0 0" mass="1.2" diaginertia="0.0029 0.0029 0.0038"/>
        <geom name="scanner_front_left_housing" class="visual" type="cylinder" size="0.08 0.05"
              material="scanner_yellow"/>
        <!-- yaw +45 deg: x axis points diagonally outward (front-left) -->
        <site name="scanner_front_left_site" quat="0.92387953 0 0 0.38268343" size="0.02"
              rgba="1 0 0 1" group="4"/>
      </body>
      <body name="scanner_rear_right" pos="-1.2 -0.7 0.4">
        <inertial pos="0 0 0" mass="1.2" diaginertia="0.0029 0.0029 0.0038"/>
        <geom name="scanner_rear_right_housing" class="visual" type="cylinder" size="0.08 0.05"
              material="scanner_yellow"/>
        <!-- yaw -135 deg: x axis points diagonally outward (rear-right) -->
        <site name="scanner_rear_right_site" quat="0.38268343 0 0 -0.92387953" size="0.02"
              rgba="1 0 0 1" group="4"/>
      </body>

      <!-- ===================== KUKA KR 90 R3100-like arm =====================
           Mounted on the deck at base (0.2, 0, 0.60) (assumption). Kinematics (datasheet,
           KR 90 R3100 extra DH as transcribed in ARTE / Robim robot libraries):
             A1 height 0.675, A1-A2 offset 0.350, A2-A3 1.350, A3-A4 offset 0.041,
             A3-wrist 1.400, wrist-flange 0.215  -> wrist-point reach 3.10 m (datasheet 3095 mm).
           Joint zero and axis directions follow the ROS-Industrial kuka_experimental URDFs
           (A1 -z, A2 +y, A3 +y, A4 -x, A5 +y, A6 -x), so qpos equals the KUKA controller angle:
           A2 = 0 is the upper arm horizontal forward, A2 = -pi/2 vertical; A3 = 0 forearm in line.
           Bodies a1..a6 use gravcomp=1 (assumption: the KR C4 compensates gravity). -->
      <body name="arm_base_link" pos="0.2 0 0.6">
        <!-- fixed arm base (no joint): 250 kg (assumption; whole arm ~1.1 t, KR QUANTEC class) -->
        <inertial pos="0 0 0.125" mass="250" diaginertia="12.4 12.4 23.4"/>
        <geom name="arm_base_visual" class="visual" type="box" size="0.375 0.375 0.125"
              pos="0 0 0.125" material="kuka_black"/>
        <geom name="arm_base_collision" class="collision" type="box" size="0.375 0.375 0.125"
              pos="0 0 0.125"/>

        <body name="a1_link" gravcomp="1">
          <!-- A1 range +-185 deg (datasheet), speed 105 deg/s = 1.833 rad/s (datasheet) -->
          <joint name="a1_joint" class="arm_main" axis="0 0 -1" range="-3.2289 3.2289"
                 user="1.8326"/>
          <inertial pos="0.1 0 0.45" mass="350" diaginertia="21.6 21.6 28.6"/>
          <geom name="a1_carousel_visual" class="visual" type="cylinder" size="0.35 0.1"
                pos="0 0 0.35" material="kuka_orange"/>
          <geom name="a1_column_visual" class="visual" type="box" size="0.3 0.26 0.2"
                pos="0.15 0 0.6" material="kuka_orange"/>
          <geom name="a1_column_collision" class="collision" type="box" size="0.3 0.26 0.3"
                pos="0.15 0 0.55"/>

          <body name="a2_link" pos="0.35 0 0.675" gravcomp="1">
            <!-- A2 range -140..-5 deg (datasheet), speed 101 deg/s = 1.763 rad/s (datasheet) -->
            <joint name="a2_joint" class="arm_main" axis="0 1 0" range="-2.4435 -0.0873"
                   user="1.7628"/>
            <!-- upper arm 200 kg (assumption), rod 1.35 m x r 0.15 m -->
            <inertial pos="0.6 0 0" mass="200" diaginertia="2.25 31.5 31.5"/>
            <geom name="a2_gearbox_visual" class="visual" type="cylinder" size="0.22 0.3"
                  zaxis="0 1 0" material="kuka_black"/>
            <geom name="a2_upper_arm_visual" class="visual" type="capsule" size="0.14"
                  fromto="0 0 0 1.35 0 0" material="kuka_orange"/>
            <geom name="a2_upper_arm_collision" class="collision" type="capsule" size="0.14"
                  fromto="0 0 0 1.35 0 0"/>

            <body name="a3_link" pos="1.35 0 0" gravcomp="1">
              <!-- A3 range -120..+155 deg (datasheet), speed 107 deg/s = 1.868 rad/s (datasheet) -->
              <joint name="a3_joint" class="arm_main" axis="0 1 0" range="-2.0944 2.7053"
                     user="1.8675"/>
              <!-- elbow housing with A4..A6 motors 150 kg (assumption), box 0.7 x 0.4 x 0.36 m -->
              <inertial pos="0.1 0 -0.03" mass="150" diaginertia="3.6 7.75 8.1"/>
              <geom name="a3_elbow_visual" class="visual" type="cylinder" size="0.2 0.22"
                    zaxis="0 1 0" material="kuka_orange"/>
              <geom name="a3_housing_visual" class="visual" type="box" size="0.3 0.18 0.16"
                    pos="0.05 0 -0.041" material="kuka_orange"/>
              <geom name="a3_housing_collision" class="collision" type="box" size="0.3 0.2 0.2"
                    pos="0.05 0 -0.041"/>

              <body name="a4_link" pos="0.5 0 -0.041" gravcomp="1">
                <!-- A4 range +-350 deg (datasheet), speed 136 deg/s = 2.374 rad/s (datasheet) -->
                <joint name="a4_joint" class="arm_wrist" axis="-1 0 0" range="-6.1087 6.1087"
                       user="2.3736"/>
                <!-- forearm tube 100 kg (assumption), rod 0.8 m x r 0.11 m -->
                <inertial pos="0.4 0 0" mass="100" diaginertia="0.6 5.6 5.6"/>
                <geom name="a4_forearm_visual" class="visual" type="capsule" size="0.11"
                      fromto="0 0 0 0.8 0 0" material="kuka_orange"/>
                <geom name="a4_forearm_collision" class="collision" type="capsule" size="0.11"
                      fromto="0 0 0 0.8 0 0"/>

                <body name="a5_link" pos="0.9 0 0" gravcomp="1">
                  <!-- A5 range +-122.5 deg (datasheet), speed 129 deg/s = 2.251 rad/s (datasheet) -->
                  <joint name="a5_joint" class="arm_wrist" axis="0 1 0" range="-2.1380 2.1380"
                         user="2.2515"/>
                  <!-- wrist 30 kg (assumption) -->
                  <inertial pos="0.05 0 0" mass="30" diaginertia="0.23 0.15 0.23"/>
                  <geom name="a5_wrist_visual" class="visual" type="cylinder" size="0.1 0.12"
                        zaxis="0 1 0" material="kuka_orange"/>
                  <geom name="a5_wrist_collision" class="collision" type="cylinder"
                        size="0.1 0.12" zaxis="0 1 0"/>

                  <body name="a6_link" pos="0.17 0 0" gravcomp="1">
                    <!-- A6 range +-350 deg (datasheet), speed 206 deg/s = 3.595 rad/s (datasheet) -->
                    <joint name="a6_joint" class="arm_wrist" axis="-1 0 0" range="-6.1087 6.1087"
                           user="3.5954"/>
                    <!-- flange 5 kg + print head 25 kg (assumption), tool rod 0.3 m x r 0.06 m,
                         COM 0.12 m beyond the flange -->
                    <inertial pos="0.165 0 0" mass="30" diaginertia="0.054 0.25 0.25"/>
                    <geom name="a6_flange_visual" class="visual" type="cylinder" size="0.08 0.0225"
                          pos="0.0225 0 0" zaxis="1 0 0" material="kuka_black"/>
                    <!-- flange: 0.215 m from the A5 axis (datasheet). Site z axis = flange normal. -->
                    <site name="flange_site" pos="0.045 0 0" quat="0.70710678 0 0.70710678 0"
                          size="0.02" group="4"/>
                    <!-- print head + nozzle, 0.30 m along the flange z axis (assumption),
                         VISUAL ONLY: it touches the wall it prints. -->
                    <geom name="print_head_visual" class="visual" type="cylinder" size="0.06 0.11"
                          pos="0.155 0 0" zaxis="1 0 0" material="kuka_black"/>
                    <geom name="nozzle_visual" class="visual" type="cylinder" size="0.015 0.04"
                          pos="0.305 0 0" zaxis="1 0 0" material="nozzle_steel"/>
                    <site name="nozzle_site" pos="0.345 0 0" quat="0.70710678 0 0.70710678 0"
                          size="0.015" rgba="0 0.6 1 1" group="4"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- Base: world-frame velocity servos (assumption). kv = 10000 N s/m, |F| <= 6000 N (0.2 g on
         ~3.1 t); yaw kv = 12000 N m s, |tau| <= 5000 N m. ctrlrange +-1.5 m/s, +-1.0 rad/s. -->
    <velocity name="base_x_joint" joint="base_x_joint" kv="10000" forcerange="-6000 6000"
              ctrlrange="-1.5 1.5"/>
    <velocity name="base_y_joint" joint="base_y_joint" kv="10000" forcerange="-6000 6000"
              ctrlrange="-1.5 1.5"/>
    <velocity name="base_yaw_joint" joint="base_yaw_joint" kv="12000" forcerange="-5000 5000"
              ctrlrange="-1.0 1.0"/>
    <!-- Arm: stiff joint position servos (assumption). kv/kp = 0.01 s on every joint, so the
         steady ramp lag is 0.01 s x path speed (1 mm at 0.1 m/s). Torque limits: rough KR 90
         class gearbox figures (assumption). ctrlrange = joint range (inheritrange). -->
    <position name="a1_joint" joint="a1_joint" kp="6e7" kv="6e5" inheritrange="1"
              forcerange="-20000 20000"/>
    <position name="a2_joint" joint="a2_joint" kp="6e7" kv="6e5" inheritrange="1"
              forcerange="-25000 25000"/>
    <position name="a3_joint" joint="a3_joint" kp="1e7" kv="1e5" inheritrange="1"
              forcerange="-12000 12000"/>
    <position name="a4_joint" joint="a4_joint" kp="2.5e5" kv="2.5e3" inheritrange="1"
              forcerange="-2500 2500"/>
    <position name="a5_joint" joint="a5_joint" kp="3e5" kv="3e3" inheritrange="1"
              forcerange="-2500 2500"/>
    <position name="a6_joint" joint="a6_joint" kp="8e4" kv="8e2" inheritrange="1"
              forcerange="-1200 1200"/>
  </actuator>

  <!-- Four support legs (paper 2.3.1: "to ensure the stability of the robot during printing").
       Deployed, they hold the platform where it stands: a weld of base_link to the world,
       inactive by default; the mission sets its relpose to the current pose and activates it
       while the arm prints (twin/sim/legs.py). solref 0.02 s: stiff, critically damped
       (assumption: leg pads on concrete do not slip under the arm's reactions). -->
  <equality>
    <weld name="support_legs" body1="world" body2="base_link" active="false" solref="0.02 1"/>
  </equality>

  <sensor>
    <gyro name="imu_gyro" site="imu_site"/>
    <accelerometer name="imu_accel" site="imu_site"/>
    <framepos name="base_pos" objtype="body" objname="base_link"/>
    <framequat name="base_quat" objtype="body" objname="base_link"/>
  </sensor>

  <!-- qpos = [base_x, base_y, base_yaw, a1..a6]; ctrl = [vx, vy, wz, a1..a6] so the position
       servos start at the keyframe posture (no transient). -->
  <keyframe>
    <!-- home: compact stowed posture over the deck (A2 -130, A3 +150, A5 +70 deg: assumption),
         nozzle pointing down at about base (0.98, 0, 1.28). -->
    <key name="home"
         qpos="0 0 0  0 -2.2689 2.6180 0 1.2217 0"
         ctrl="0 0 0  0 -2.2689 2.6180 0 1.2217 0"/>
    <!-- print_ready: nozzle pointing down at base (2.70, 0, 0.50), i.e. 1.5 m ahead of the front
         edge and 0.5 m above the floor (IK solution, A2 -32.0, A3 +74.5, A5 +47.5 deg). -->
    <key name="print_ready"
         qpos="0 0 0  0 -0.5585 1.2996 0 0.8297 0"
         ctrl="0 0 0  0 -0.5585 1.2996 0 0.8297 0"/>
  </keyframe>
</mujoco>
