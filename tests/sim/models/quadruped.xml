<!--
  A small quadruped in the MuJoCo Menagerie style (Unitree Go2-like layout, made for the tests): a
  trunk on a free joint, four legs of three hinges (abduction, hip, knee) driven by torque motors,
  a bare "imu" site (no sensors: attach them with imu_sites / --imu-site imu), a "home" keyframe
  standing on a floor with the feet just touching, contacts on, and an inline mesh on the trunk.
  Standing pose: hip 0.8 rad, knee -1.6 rad puts each foot under its hip; the trunk sits at
  z = 0.2 (cos 0.8 + cos 0.8) + 0.02 (foot radius) = 0.29867 m.
-->
<mujoco model="quadruped">
  <compiler angle="radian"/>
  <option timestep="0.002" integrator="implicitfast"/>
  <default>
    <default class="quadruped">
      <joint damping="0.1" armature="0.01" frictionloss="0.05"/>
      <geom contype="0" conaffinity="0" group="2"/>
      <default class="abduction">
        <joint axis="1 0 0" range="-1.05 1.05"/>
        <motor ctrlrange="-23.7 23.7"/>
      </default>
      <default class="hip">
        <joint axis="0 1 0" range="-1.57 3.49"/>
        <motor ctrlrange="-23.7 23.7"/>
      </default>
      <default class="knee">
        <joint axis="0 1 0" range="-2.72 -0.84"/>
        <motor ctrlrange="-45.4 45.4"/>
      </default>
      <default class="foot">
        <geom type="sphere" size="0.02" contype="1" conaffinity="1" condim="3" friction="0.8 0.02 0.01" group="3"/>
      </default>
    </default>
  </default>
  <asset>
    <mesh name="trunk_shell" vertex="-0.19 -0.095 -0.05  0.19 -0.095 -0.05  0.19 0.095 -0.05  -0.19 0.095 -0.05
                                     -0.17 -0.08 0.05  0.17 -0.08 0.05  0.17 0.08 0.05  -0.17 0.08 0.05"/>
  </asset>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 0.05" contype="1" conaffinity="1"/>
    <body name="base" pos="0 0 0.29867" childclass="quadruped">
      <freejoint name="root"/>
      <inertial pos="0 0 0" mass="6" diaginertia="0.03 0.08 0.1"/>
      <geom name="trunk" type="mesh" mesh="trunk_shell" mass="0"/>
      <geom name="trunk_collision" type="box" size="0.19 0.095 0.05" mass="0" contype="1" conaffinity="1" group="3"/>
      <site name="imu" pos="-0.02 0 0.01"/>
      <body name="FR_hip" pos="0.19 -0.05 0">
        <inertial pos="0 -0.02 0" mass="0.5" diaginertia="0.0004 0.0006 0.0004"/>
        <joint name="FR_hip_joint" class="abduction"/>
        <geom type="cylinder" size="0.04 0.02" zaxis="0 1 0" mass="0"/>
        <body name="FR_thigh" pos="0 -0.08 0">
          <inertial pos="0 0 -0.03" mass="0.6" diaginertia="0.003 0.003 0.0005"/>
          <joint name="FR_thigh_joint" class="hip"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.2" size="0.02" mass="0"/>
          <body name="FR_calf" pos="0 0 -0.2">
            <inertial pos="0 0 -0.1" mass="0.15" diaginertia="0.001 0.001 0.0001"/>
            <joint name="FR_calf_joint" class="knee"/>
            <geom type="capsule" fromto="0 0 0 0 0 -0.2" size="0.012" mass="0"/>
            <geom name="FR" class="foot" pos="0 0 -0.2" mass="0"/>
          </body>
        </body>
      </body>
      <body name="FL_hip" pos="0.19 0.05 0">
        <inertial pos="0 0.02 0" mass="0.5" diaginertia="0.0004 0.0006 0.0004"/>
        <joint name="FL_hip_joint" class="abduction"/>
        <geom type="cylinder" size="0.04 0.02" zaxis="0 1 0" mass="0"/>
        <body name="FL_thigh" pos="0 0.08 0">
          <inertial pos="0 0 -0.03" mass="0.6" diaginertia="0.003 0.003 0.0005"/>
          <joint name="FL_thigh_joint" class="hip"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.2" size="0.02" mass="0"/>
          <body name="FL_calf" pos="0 0 -0.2">
            <inertial pos="0 0 -0.1" mass="0.15" diaginertia="0.001 0.001 0.0001"/>
            <joint name="FL_calf_joint" class="knee"/>
            <geom type="capsule" fromto="0 0 0 0 0 -0.2" size="0.012" mass="0"/>
            <geom name="FL" class="foot" pos="0 0 -0.2" mass="0"/>
          </body>
        </body>
      </body>
      <body name="RR_hip" pos="-0.19 -0.05 0">
        <inertial pos="0 -0.02 0" mass="0.5" diaginertia="0.0004 0.0006 0.0004"/>
        <joint name="RR_hip_joint" class="abduction"/>
        <geom type="cylinder" size="0.04 0.02" zaxis="0 1 0" mass="0"/>
        <body name="RR_thigh" pos="0 -0.08 0">
          <inertial pos="0 0 -0.03" mass="0.6" diaginertia="0.003 0.003 0.0005"/>
          <joint name="RR_thigh_joint" class="hip"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.2" size="0.02" mass="0"/>
          <body name="RR_calf" pos="0 0 -0.2">
            <inertial pos="0 0 -0.1" mass="0.15" diaginertia="0.001 0.001 0.0001"/>
            <joint name="RR_calf_joint" class="knee"/>
            <geom type="capsule" fromto="0 0 0 0 0 -0.2" size="0.012" mass="0"/>
            <geom name="RR" class="foot" pos="0 0 -0.2" mass="0"/>
          </body>
        </body>
      </body>
      <body name="RL_hip" pos="-0.19 0.05 0">
        <inertial pos="0 0.02 0" mass="0.5" diaginertia="0.0004 0.0006 0.0004"/>
        <joint name="RL_hip_joint" class="abduction"/>
        <geom type="cylinder" size="0.04 0.02" zaxis="0 1 0" mass="0"/>
        <body name="RL_thigh" pos="0 0.08 0">
          <inertial pos="0 0 -0.03" mass="0.6" diaginertia="0.003 0.003 0.0005"/>
          <joint name="RL_thigh_joint" class="hip"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.2" size="0.02" mass="0"/>
          <body name="RL_calf" pos="0 0 -0.2">
            <inertial pos="0 0 -0.1" mass="0.15" diaginertia="0.001 0.001 0.0001"/>
            <joint name="RL_calf_joint" class="knee"/>
            <geom type="capsule" fromto="0 0 0 0 0 -0.2" size="0.012" mass="0"/>
            <geom name="RL" class="foot" pos="0 0 -0.2" mass="0"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor class="abduction" name="FR_hip" joint="FR_hip_joint"/>
    <motor class="hip" name="FR_thigh" joint="FR_thigh_joint"/>
    <motor class="knee" name="FR_calf" joint="FR_calf_joint"/>
    <motor class="abduction" name="FL_hip" joint="FL_hip_joint"/>
    <motor class="hip" name="FL_thigh" joint="FL_thigh_joint"/>
    <motor class="knee" name="FL_calf" joint="FL_calf_joint"/>
    <motor class="abduction" name="RR_hip" joint="RR_hip_joint"/>
    <motor class="hip" name="RR_thigh" joint="RR_thigh_joint"/>
    <motor class="knee" name="RR_calf" joint="RR_calf_joint"/>
    <motor class="abduction" name="RL_hip" joint="RL_hip_joint"/>
    <motor class="hip" name="RL_thigh" joint="RL_thigh_joint"/>
    <motor class="knee" name="RL_calf" joint="RL_calf_joint"/>
  </actuator>
  <keyframe>
    <key name="home" qpos="0 0 0.29867 1 0 0 0  0 0.8 -1.6  0 0.8 -1.6  0 0.8 -1.6  0 0.8 -1.6"
         ctrl="0 0 0  0 0 0  0 0 0  0 0 0"/>
  </keyframe>
</mujoco>
