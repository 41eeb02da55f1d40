<!--
  A quadrotor in the MuJoCo Menagerie style (Skydio X2-like, made for the tests): one rigid airframe
  on a free joint, four thrusters as site actuators (thrust along the rotor axis and a reaction
  torque, gear "0 0 1 0 0 +-0.0201", inputs 0..13 N), an IMU site with a gyro and an accelerometer,
  a floor with contacts, and a "hover" keyframe at 0.3 m whose ctrl balances the weight
  (1.325 kg * 9.81 / 4 = 3.2495625 N per rotor).
-->
<mujoco model="quadrotor">
  <compiler angle="radian"/>
  <option timestep="0.002" density="1.225" viscosity="1.8e-5"/>
  <default>
    <default class="quadrotor">
      <geom contype="0" conaffinity="0" mass="0"/>
      <site group="5"/>
      <motor ctrlrange="0 13"/>
    </default>
  </default>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 0.05" contype="1" conaffinity="1"/>
    <body name="airframe" pos="0 0 0.3" childclass="quadrotor">
      <freejoint name="root"/>
      <inertial pos="0 0 0" mass="1.325" diaginertia="0.0366 0.0548 0.0784"/>
      <geom name="hull" type="box" size="0.1 0.06 0.03"/>
      <geom name="hull_collision" type="box" size="0.16 0.16 0.03" contype="1" conaffinity="1" group="3"/>
      <geom type="cylinder" size="0.07 0.005" pos="0.15 0.15 0.04"/>
      <geom type="cylinder" size="0.07 0.005" pos="-0.15 0.15 0.04"/>
      <geom type="cylinder" size="0.07 0.005" pos="-0.15 -0.15 0.04"/>
      <geom type="cylinder" size="0.07 0.005" pos="0.15 -0.15 0.04"/>
      <site name="imu" pos="0 0 0.02"/>
      <site name="thrust1" pos="-0.15 -0.15 0.04"/>
      <site name="thrust2" pos="-0.15 0.15 0.04"/>
      <site name="thrust3" pos="0.15 0.15 0.04"/>
      <site name="thrust4" pos="0.15 -0.15 0.04"/>
    </body>
  </worldbody>
  <actuator>
    <motor class="quadrotor" name="thrust1" site="thrust1" gear="0 0 1 0 0 -.0201"/>
    <motor class="quadrotor" name="thrust2" site="thrust2" gear="0 0 1 0 0 .0201"/>
    <motor class="quadrotor" name="thrust3" site="thrust3" gear="0 0 1 0 0 -.0201"/>
    <motor class="quadrotor" name="thrust4" site="thrust4" gear="0 0 1 0 0 .0201"/>
  </actuator>
  <sensor>
    <gyro name="body_gyro" site="imu"/>
    <accelerometer name="body_linacc" site="imu"/>
    <framequat name="body_quat" objtype="site" objname="imu"/>
  </sensor>
  <keyframe>
    <key name="hover" qpos="0 0 0.3 1 0 0 0" ctrl="3.2495625 3.2495625 3.2495625 3.2495625"/>
  </keyframe>
</mujoco>
