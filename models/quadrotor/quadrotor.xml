<!--
  quad_ctrl quadrotor: a 0.74 kg X-frame quadrotor for attitude-control research.

  Frames: MuJoCo world is z-up. Body axes: x forward, y left, z up (FLU). Rotors are
  numbered counter-clockwise seen from above, starting front-right:
    rotor1 (+x,-y) front-right, CCW      rotor2 (+x,+y) front-left, CW
    rotor3 (-x,+y) rear-left,   CCW      rotor4 (-x,-y) rear-right, CW
  Diagonal rotors (1,3) and (2,4) spin the same way. A CCW rotor pushes the body CW, so its
  yaw gear is -k; a CW rotor's is +k. See README.md for the sources of every number.

  The free joint here is the free-flight mount. quad_ctrl.model replaces it with a ball joint at
  the centre of mass for the attitude test stand (MjSpec edit, not string editing).
-->
<mujoco model="quadrotor">
  <compiler angle="radian" autolimits="true"/>

  <!-- 1 ms RK4: the paper's gains need a control period below 2 J/a = 3.7 ms (paper-notes). -->
  <option timestep="0.001" integrator="RK4" density="0" viscosity="0"/>

  <default>
    <default class="quad">
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2" density="0"/>
      </default>
      <default class="collision">
        <geom group="3" density="0" condim="3"/>
      </default>
      <default class="rotor">
        <!-- 0..4 N per rotor: thrust-to-weight 2.2 for 0.74 kg (hover 1.815 N per rotor).
             First-order motor lag: filterexact with time constant 0.02 s (spin-up time constants
             of 7-9 inch props on 2212-class motors are 15-40 ms in published bench tests);
             actearly makes the force use the updated state (a pure first-order lag from ctrl).
             Scenarios may change it ([rotors] time_constant) and add a transport delay. -->
        <general ctrlrange="0 4" dyntype="filterexact" dynprm="0.02" actearly="true"
                 gaintype="fixed" gainprm="1"/>
      </default>
      <default class="ideal_torque">
        <!-- Ideal body torque at the CoM, no limit: the paper's set-up (labelled as such). -->
        <motor ctrllimited="false"/>
      </default>
      <site group="4" size="0.005"/>
    </default>
  </default>

  <!-- Aerodynamic coefficients the testbed's gust model reads (see README.md for sources):
       k_flap: rotor blade-flapping hub moment per edgewise airspeed [N m/(m/s)];
       drag_coefficient: linear rotor-drag force per airspeed along body x, y, z [N/(m/s)]. -->
  <custom>
    <numeric name="quad_ctrl_k_flap" data="0.02"/>
    <numeric name="quad_ctrl_drag_coefficient" data="0.3 0.3 0.15"/>
  </custom>

  <asset>
    <material name="frame" rgba="0.15 0.15 0.17 1"/>
    <material name="arm" rgba="0.25 0.25 0.28 1"/>
    <material name="motor" rgba="0.6 0.6 0.62 1"/>
    <material name="prop_front" rgba="0.85 0.2 0.15 0.6"/>
    <material name="prop_rear" rgba="0.2 0.4 0.85 0.6"/>
    <material name="battery" rgba="0.9 0.75 0.2 1"/>
  </asset>

  <worldbody>
    <body name="quad" pos="0 0 1" childclass="quad">
      <freejoint name="root"/>
      <!-- Mass 0.74 kg: paper Sec. 5. Inertia: the paper's J = diag(0.004, 0.004, 0.0084)
           breaks A + B >= C (MuJoCo refuses it). Nearest physical plant: Jxx = Jyy raised to
           0.0042 (+5 %), Jzz kept at 0.0084 (the flat-plate limit A + B = C). -->
      <inertial pos="0 0 0" mass="0.74" diaginertia="0.0042 0.0042 0.0084"/>
      <camera name="track" mode="trackcom" pos="0 -0.9 0.45" xyaxes="1 0 0 0 0.45 0.9"/>

      <site name="imu" pos="0 0 0"/>
      <site name="rotor1" pos="0.12 -0.12 0.025"/>
      <site name="rotor2" pos="0.12 0.12 0.025"/>
      <site name="rotor3" pos="-0.12 0.12 0.025"/>
      <site name="rotor4" pos="-0.12 -0.12 0.025"/>

      <geom name="hub" class="visual" type="box" size="0.05 0.04 0.015" material="frame"/>
      <geom name="battery" class="visual" type="box" size="0.035 0.02 0.012" pos="0 0 -0.025"
            material="battery"/>
      <geom name="arm13" class="visual" type="capsule" size="0.008" fromto="0.12 -0.12 0 -0.12 0.12 0"
            material="arm"/>
      <geom name="arm24" class="visual" type="capsule" size="0.008" fromto="0.12 0.12 0 -0.12 -0.12 0"
            material="arm"/>
      <geom name="motor1" class="visual" type="cylinder" size="0.014 0.012" pos="0.12 -0.12 0.01"
            material="motor"/>
      <geom name="motor2" class="visual" type="cylinder" size="0.014 0.012" pos="0.12 0.12 0.01"
            material="motor"/>
      <geom name="motor3" class="visual" type="cylinder" size="0.014 0.012" pos="-0.12 0.12 0.01"
            material="motor"/>
      <geom name="motor4" class="visual" type="cylinder" size="0.014 0.012" pos="-0.12 -0.12 0.01"
            material="motor"/>
      <geom name="prop1" class="visual" type="cylinder" size="0.075 0.002" pos="0.12 -0.12 0.025"
            material="prop_front"/>
      <geom name="prop2" class="visual" type="cylinder" size="0.075 0.002" pos="0.12 0.12 0.025"
            material="prop_front"/>
      <geom name="prop3" class="visual" type="cylinder" size="0.075 0.002" pos="-0.12 0.12 0.025"
            material="prop_rear"/>
      <geom name="prop4" class="visual" type="cylinder" size="0.075 0.002" pos="-0.12 -0.12 0.025"
            material="prop_rear"/>
      <geom name="collision" class="collision" type="box" size="0.17 0.17 0.03"/>
    </body>
  </worldbody>

  <actuator>
    <!-- Rotor i: thrust along body +z at its site, plus yaw reaction torque +-k per newton.
         k = 0.02 m (drag-to-thrust coefficient ratio c_Q/c_T of a 7-8 inch propeller). -->
    <general name="rotor1" class="rotor" site="rotor1" gear="0 0 1 0 0 -0.02"/>
    <general name="rotor2" class="rotor" site="rotor2" gear="0 0 1 0 0 0.02"/>
    <general name="rotor3" class="rotor" site="rotor3" gear="0 0 1 0 0 -0.02"/>
    <general name="rotor4" class="rotor" site="rotor4" gear="0 0 1 0 0 0.02"/>
    <!-- Ideal body torques at the centre of mass (the imu site frame is the body frame). -->
    <motor name="torque_x" class="ideal_torque" site="imu" gear="0 0 0 1 0 0"/>
    <motor name="torque_y" class="ideal_torque" site="imu" gear="0 0 0 0 1 0"/>
    <motor name="torque_z" class="ideal_torque" site="imu" gear="0 0 0 0 0 1"/>
  </actuator>

  <sensor>
    <gyro name="gyro" site="imu"/>
    <accelerometer name="accel" site="imu"/>
    <framequat name="quat" objtype="site" objname="imu"/>
    <!-- Position and velocity of the IMU in the world (what a motion-capture or GNSS/baro fix
         gives); used by the free-flight altitude hold. -->
    <framepos name="pos" objtype="site" objname="imu"/>
    <framelinvel name="vel" objtype="site" objname="imu"/>
  </sensor>

  <keyframe>
    <!-- Hover: each rotor carries m g / 4 = 0.74 * 9.81 / 4 = 1.81485 N. -->
    <key name="hover" qpos="0 0 1 1 0 0 0" ctrl="1.81485 1.81485 1.81485 1.81485 0 0 0"
         act="1.81485 1.81485 1.81485 1.81485"/>
  </keyframe>
</mujoco>
