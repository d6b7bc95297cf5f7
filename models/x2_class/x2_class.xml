<!--
  quad_ctrl x2_class: a 1.325 kg camera drone with the physical parameters of the Skydio X2
  model in MuJoCo Menagerie (mass, inertia, rotor layout, thrust range, yaw coefficient), written
  for quad_ctrl with a corrected yaw allocation. See README.md for every number's source.

  Frames: world z-up. Body axes: x forward, y left, z up (FLU). The body origin is NOT the
  centre of mass: the CoM sits 0.054 m above it (as in Menagerie's X2), so the test stand's
  ball joint is placed at the CoM by quad_ctrl, not at the origin.

  Rotors numbered as quad_ctrl's quadrotor (counter-clockwise from front-right):
    rotor1 (+0.14,-0.18) front-right CCW (yaw gear -k)   = Menagerie thrust4
    rotor2 (+0.14,+0.18) front-left  CW  (yaw gear +k)   = Menagerie thrust3
    rotor3 (-0.14,+0.18) rear-left   CCW (yaw gear -k)   = Menagerie thrust2
    rotor4 (-0.14,-0.18) rear-right  CW  (yaw gear +k)   = Menagerie thrust1
  Diagonal rotors (1,3) and (2,4) share a yaw sign: allocation rank 4. (Menagerie's file gave
  the two right-hand rotors the same sign, which makes the allocation rank 3.)

  This file has no position/velocity sensors and no ideal torque actuators: quad_ctrl adds them
  with MjSpec (summary.json lists what was added).
-->
<mujoco model="x2_class">
  <compiler angle="radian" autolimits="true"/>

  <option timestep="0.001" integrator="RK4" density="0" viscosity="0"/>

  <default>
    <default class="x2c">
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2" density="0"/>
      </default>
      <default class="collision">
        <geom group="3" density="0" condim="3"/>
      </default>
      <default class="rotor">
        <!-- 0..13 N per rotor (Menagerie X2 ctrlrange); first-order motor lag 30 ms (stated
             assumption, README); actearly: a pure first-order lag from ctrl. -->
        <general ctrlrange="0 13" dyntype="filterexact" dynprm="0.03" actearly="true"
                 gaintype="fixed" gainprm="1"/>
      </default>
      <site group="4" size="0.006"/>
    </default>
  </default>

  <custom>
    <!-- gust coefficients (README): flapping moment per airspeed [N m/(m/s)], linear rotor
         drag per airspeed along body x, y, z [N/(m/s)] -->
    <numeric name="quad_ctrl_k_flap" data="0.05"/>
    <numeric name="quad_ctrl_drag_coefficient" data="0.53 0.53 0.27"/>
  </custom>

  <asset>
    <material name="shell" rgba="0.92 0.92 0.94 1"/>
    <material name="dark" rgba="0.12 0.12 0.14 1"/>
    <material name="prop" rgba="0.3 0.3 0.35 0.5"/>
  </asset>

  <worldbody>
    <body name="quad" pos="0 0 1" childclass="x2c">
      <freejoint name="root"/>
      <!-- Mass and inertia of Menagerie's X2 as MuJoCo computes them from its mass-carrying
           geoms (four 0.25 kg rotor ellipsoids and a 0.325 kg body ellipsoid): CoM (0, 0,
           0.05396) m, body-frame inertia at the CoM with the x-z product of inertia. -->
      <inertial pos="0 0 0.0539623" mass="1.325"
                fullinertia="0.0366517 0.0254117 0.060528 0 -0.0021 0"/>
      <camera name="track" mode="trackcom" pos="0 -1.6 0.8" xyaxes="1 0 0 0 0.45 0.9"/>

      <site name="imu" pos="0 0 0.02"/>
      <site name="rotor1" pos="0.14 -0.18 0.08"/>
      <site name="rotor2" pos="0.14 0.18 0.08"/>
      <site name="rotor3" pos="-0.14 0.18 0.05"/>
      <site name="rotor4" pos="-0.14 -0.18 0.05"/>

      <geom name="fuselage" class="visual" type="box" size="0.11 0.03 0.025" pos="0 0 0.04"
            material="shell"/>
      <geom name="gimbal" class="visual" type="sphere" size="0.022" pos="0.12 0 0.02"
            material="dark"/>
      <geom name="arm1" class="visual" type="capsule" size="0.008"
            fromto="0.03 -0.02 0.065 0.14 -0.18 0.075" material="dark"/>
      <geom name="arm2" class="visual" type="capsule" size="0.008"
            fromto="0.03 0.02 0.065 0.14 0.18 0.075" material="dark"/>
      <geom name="arm3" class="visual" type="capsule" size="0.008"
            fromto="-0.03 0.02 0.045 -0.14 0.18 0.045" material="dark"/>
      <geom name="arm4" class="visual" type="capsule" size="0.008"
            fromto="-0.03 -0.02 0.045 -0.14 -0.18 0.045" material="dark"/>
      <geom name="prop1" class="visual" type="cylinder" size="0.13 0.002" pos="0.14 -0.18 0.08"
            material="prop"/>
      <geom name="prop2" class="visual" type="cylinder" size="0.13 0.002" pos="0.14 0.18 0.08"
            material="prop"/>
      <geom name="prop3" class="visual" type="cylinder" size="0.13 0.002" pos="-0.14 0.18 0.05"
            material="prop"/>
      <geom name="prop4" class="visual" type="cylinder" size="0.13 0.002" pos="-0.14 -0.18 0.05"
            material="prop"/>
      <geom name="collision" class="collision" type="box" size="0.27 0.31 0.04" pos="0 0 0.05"/>
    </body>
  </worldbody>

  <actuator>
    <!-- thrust along body +z at the rotor site plus the yaw reaction torque +-k per newton,
         k = 0.0201 m (Menagerie X2's gear) -->
    <general name="rotor1" class="rotor" site="rotor1" gear="0 0 1 0 0 -0.0201"/>
    <general name="rotor2" class="rotor" site="rotor2" gear="0 0 1 0 0 0.0201"/>
    <general name="rotor3" class="rotor" site="rotor3" gear="0 0 1 0 0 -0.0201"/>
    <general name="rotor4" class="rotor" site="rotor4" gear="0 0 1 0 0 0.0201"/>
  </actuator>

  <sensor>
    <gyro name="gyro" site="imu"/>
    <accelerometer name="accel" site="imu"/>
    <framequat name="quat" objtype="site" objname="imu"/>
  </sensor>
</mujoco>
