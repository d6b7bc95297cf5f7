<!--
  quad_ctrl micro: a 27 g Crazyflie 2.x-class nano quadrotor from published system
  identification (Foerster 2015, ETH Zurich, as used by Bitcraze's firmware and CrazyS).
  See README.md for every number's source.

  Frames: world z-up. Body axes: x forward, y left, z up (FLU), origin at the centre of mass.
  X configuration, arm (CoM to motor) 0.046 m, so each rotor sits at (+-0.0325, +-0.0325) m.
  Rotors numbered counter-clockwise from front-right (as quad_ctrl's quadrotor):
    rotor1 front-right CCW (yaw gear -k)   rotor2 front-left CW (+k)
    rotor3 rear-left   CCW (-k)            rotor4 rear-right CW (+k)
  Diagonal rotors share a yaw sign (allocation rank 4).

  quad_ctrl adds the position/velocity sensors and the ideal torque actuators with MjSpec.
  Menagerie's own Crazyflie (cf2.xml) drives one body thrust and three body moments; quad_ctrl
  refuses that form (it needs four rotors) and ships this four-rotor model instead.
-->
<mujoco model="micro">
  <compiler angle="radian" autolimits="true"/>

  <option timestep="0.001" integrator="RK4" density="0" viscosity="0"/>

  <default>
    <default class="micro">
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2" density="0"/>
      </default>
      <default class="collision">
        <geom group="3" density="0" condim="3"/>
      </default>
      <default class="rotor">
        <!-- 0..0.15917 N per rotor: Foerster's PWM-to-thrust fit at full PWM (0.091492681 +
             0.067673604 N); first-order motor lag 18.75 ms (README). -->
        <general ctrlrange="0 0.15917" dyntype="filterexact" dynprm="0.01875" actearly="true"
                 gaintype="fixed" gainprm="1"/>
      </default>
      <site group="4" size="0.002"/>
    </default>
  </default>

  <custom>
    <!-- aerodynamic coefficients (README): gust flapping moment per air-relative speed
         [N m/(m/s)]; the vehicle's linear drag D along body x, y, z [N s/m] (Foerster 2015's
         rotor drag at hover rotor speed), applied in free flight ([vehicle] drag) -->
    <numeric name="quad_ctrl_k_flap" data="0.000324"/>
    <numeric name="quad_ctrl_drag_coefficient" data="0.0083 0.0083 0.0094"/>
  </custom>

  <asset>
    <material name="pcb" rgba="0.1 0.1 0.1 1"/>
    <material name="motor" rgba="0.7 0.7 0.72 1"/>
    <material name="prop" rgba="0.85 0.85 0.9 0.6"/>
  </asset>

  <worldbody>
    <body name="quad" pos="0 0 1" childclass="micro">
      <freejoint name="root"/>
      <!-- Foerster 2015: m = 0.027 kg and the identified inertia tensor (with its products of
           inertia) in kg m^2. -->
      <inertial pos="0 0 0" mass="0.027"
                fullinertia="1.6571710e-5 1.6655602e-5 2.9261652e-5 0.830806e-6 0.718277e-6 1.800197e-6"/>
      <camera name="track" mode="trackcom" pos="0 -0.25 0.125" xyaxes="1 0 0 0 0.45 0.9"/>

      <site name="imu" pos="0 0 0"/>
      <site name="rotor1" pos="0.0325269 -0.0325269 0"/>
      <site name="rotor2" pos="0.0325269 0.0325269 0"/>
      <site name="rotor3" pos="-0.0325269 0.0325269 0"/>
      <site name="rotor4" pos="-0.0325269 -0.0325269 0"/>

      <geom name="pcb" class="visual" type="box" size="0.016 0.016 0.002" material="pcb"/>
      <geom name="arm13" class="visual" type="capsule" size="0.002"
            fromto="0.0325 -0.0325 0 -0.0325 0.0325 0" material="pcb"/>
      <geom name="arm24" class="visual" type="capsule" size="0.002"
            fromto="0.0325 0.0325 0 -0.0325 -0.0325 0" material="pcb"/>
      <geom name="motor1" class="visual" type="cylinder" size="0.0035 0.005"
            pos="0.0325 -0.0325 -0.003" material="motor"/>
      <geom name="motor2" class="visual" type="cylinder" size="0.0035 0.005"
            pos="0.0325 0.0325 -0.003" material="motor"/>
      <geom name="motor3" class="visual" type="cylinder" size="0.0035 0.005"
            pos="-0.0325 0.0325 -0.003" material="motor"/>
      <geom name="motor4" class="visual" type="cylinder" size="0.0035 0.005"
            pos="-0.0325 -0.0325 -0.003" material="motor"/>
      <geom name="prop1" class="visual" type="cylinder" size="0.0225 0.0005"
            pos="0.0325 -0.0325 0.003" material="prop"/>
      <geom name="prop2" class="visual" type="cylinder" size="0.0225 0.0005"
            pos="0.0325 0.0325 0.003" material="prop"/>
      <geom name="prop3" class="visual" type="cylinder" size="0.0225 0.0005"
            pos="-0.0325 0.0325 0.003" material="prop"/>
      <geom name="prop4" class="visual" type="cylinder" size="0.0225 0.0005"
            pos="-0.0325 -0.0325 0.003" material="prop"/>
      <geom name="collision" class="collision" type="box" size="0.055 0.055 0.008"/>
    </body>
  </worldbody>

  <actuator>
    <!-- thrust along body +z at the rotor site plus the yaw reaction torque +-k per newton,
         k = kM / kF = 7.94e-12 / 3.16e-10 = 0.025127 m (Foerster 2015's identified torque and
         thrust coefficients, N m/rpm^2 and N/rpm^2; README) -->
    <general name="rotor1" class="rotor" site="rotor1" gear="0 0 1 0 0 -0.025127"/>
    <general name="rotor2" class="rotor" site="rotor2" gear="0 0 1 0 0 0.025127"/>
    <general name="rotor3" class="rotor" site="rotor3" gear="0 0 1 0 0 -0.025127"/>
    <general name="rotor4" class="rotor" site="rotor4" gear="0 0 1 0 0 0.025127"/>
  </actuator>

  <sensor>
    <gyro name="gyro" site="imu"/>
    <accelerometer name="accel" site="imu"/>
    <framequat name="quat" objtype="site" objname="imu"/>
  </sensor>
</mujoco>
