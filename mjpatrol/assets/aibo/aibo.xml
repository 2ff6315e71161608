<!--
  AIBO-like quadruped (Sony ERS-7 proportions), robot only: scene.xml adds floor and light.
  Numbers and their sources: docs/quadruped.md. Angles in radians (compiler below).
  Frames: body x forward, y left, z up. Legs FL, FR, RL, RR, each abduction (x axis),
  hip pitch (y axis), knee (y axis); front knees bend backward (elbow), rear knees forward.
  Geoms: class "visual" (group 2, no contact, no mass), class "collision" (group 3, carries
  the mass). The legs never touch their own torso or head (explicit excludes below).
-->
<mujoco model="aibo">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast"/>

  <default>
    <default class="aibo">
      <joint damping="0.02" armature="0.002" frictionloss="0.005"/>
      <position kp="12" kv="0.15" forcerange="-2.5 2.5" inheritrange="1"/>
      <default class="abduction">
        <joint axis="1 0 0" range="-0.6 0.6"/>
      </default>
      <default class="hip">
        <joint axis="0 1 0" range="-2.0 2.0"/>
      </default>
      <default class="knee_front">
        <joint axis="0 1 0" range="-2.2 0.3"/>
      </default>
      <default class="knee_rear">
        <joint axis="0 1 0" range="-0.3 2.2"/>
      </default>
      <default class="neck_tilt">
        <joint axis="0 1 0" range="-0.1 1.4"/>
        <position kp="20" kv="0.6" forcerange="-1.5 1.5"/>
      </default>
      <default class="head_pan">
        <joint axis="0 0 1" range="-1.55 1.55"/>
        <position kp="20" kv="0.6" forcerange="-1.5 1.5"/>
      </default>
      <default class="head_tilt">
        <joint axis="0 1 0" range="-0.3 0.8"/>
        <position kp="20" kv="0.6" forcerange="-1.5 1.5"/>
      </default>
      <default class="visual">
        <geom type="capsule" contype="0" conaffinity="0" group="2" density="0" material="shell"/>
      </default>
      <default class="collision">
        <!-- hard plastic shell (torso, neck, head, legs): 0.35, the middle of the
             static friction against itself of PC/ABS (0.2) and polycarbonate (0.52),
             Shackelford, Materials Science and Engineering Handbook, CRC 2001, Table 399;
             a contact takes the larger of its two geoms' friction (MuJoCo's default) -->
        <geom group="3" friction="0.35 0.02 0.002" solref="0.005 1"/>
        <default class="foot">
          <geom type="sphere" size="0.012" friction="1.2 0.02 0.002" priority="1"
                condim="3" solimp="0.9 0.95 0.001"/>
        </default>
      </default>
      <site group="4" size="0.005" rgba="1 0.2 0.2 1"/>
    </default>
  </default>

  <asset>
    <material name="shell" rgba="0.85 0.85 0.88 1" specular="0.3" shininess="0.4"/>
    <material name="dark" rgba="0.15 0.15 0.17 1"/>
    <!-- The patch a follower tracks; aibo.py sets its colour and emission. -->
    <material name="patch" rgba="1 0.35 0 1" emission="1"/>
  </asset>

  <worldbody>
    <body name="torso" pos="0 0 0.135" childclass="aibo">
      <freejoint name="root"/>
      <geom name="torso_collision" class="collision" type="box" size="0.10 0.05 0.035" mass="0.94"/>
      <geom name="torso_visual" class="visual" type="ellipsoid" size="0.105 0.055 0.04"/>
      <!-- 0.09 x 0.07 m: the range estimator measures its height (docs/perception.md) -->
      <geom name="rear_patch" class="visual" type="box" size="0.002 0.045 0.035"
            pos="-0.106 0 0.0" material="patch"/>
      <geom name="tail" class="visual" size="0.006" fromto="-0.098 0 0.042 -0.108 0 0.072"
            material="dark"/>
      <site name="imu" pos="0 0 0"/>

      <!-- legs: hips at the torso corners -->
      <body name="FL_hip" pos="0.075 0.055 -0.02">
        <inertial pos="0 0 0" mass="0.02" diaginertia="4e-6 4e-6 4e-6"/>
        <joint name="FL_abduction" class="abduction"/>
        <geom class="visual" type="sphere" size="0.018"/>
        <body name="FL_thigh">
          <joint name="FL_hip" class="hip"/>
          <geom name="FL_thigh" class="collision" type="capsule" size="0.014" fromto="0 0 0 0 0 -0.07" mass="0.06"/>
          <geom class="visual" size="0.016" fromto="0 0 0 0 0 -0.07"/>
          <body name="FL_shank" pos="0 0 -0.07">
            <joint name="FL_knee" class="knee_front"/>
            <geom name="FL_shank" class="collision" type="capsule" size="0.01" fromto="0 0 0 0 0 -0.06" mass="0.035"/>
            <geom class="visual" size="0.012" fromto="0 0 0 0 0 -0.065" material="dark"/>
            <geom name="FL_foot" class="foot" pos="0 0 -0.075" mass="0.005"/>
            <site name="FL_foot" pos="0 0 -0.075"/>
          </body>
        </body>
      </body>
      <body name="FR_hip" pos="0.075 -0.055 -0.02">
        <inertial pos="0 0 0" mass="0.02" diaginertia="4e-6 4e-6 4e-6"/>
        <joint name="FR_abduction" class="abduction"/>
        <geom class="visual" type="sphere" size="0.018"/>
        <body name="FR_thigh">
          <joint name="FR_hip" class="hip"/>
          <geom name="FR_thigh" class="collision" type="capsule" size="0.014" fromto="0 0 0 0 0 -0.07" mass="0.06"/>
          <geom class="visual" size="0.016" fromto="0 0 0 0 0 -0.07"/>
          <body name="FR_shank" pos="0 0 -0.07">
            <joint name="FR_knee" class="knee_front"/>
            <geom name="FR_shank" class="collision" type="capsule" size="0.01" fromto="0 0 0 0 0 -0.06" mass="0.035"/>
            <geom class="visual" size="0.012" fromto="0 0 0 0 0 -0.065" material="dark"/>
            <geom name="FR_foot" class="foot" pos="0 0 -0.075" mass="0.005"/>
            <site name="FR_foot" pos="0 0 -0.075"/>
          </body>
        </body>
      </body>
      <body name="RL_hip" pos="-0.075 0.055 -0.02">
        <inertial pos="0 0 0" mass="0.02" diaginertia="4e-6 4e-6 4e-6"/>
        <joint name="RL_abduction" class="abduction"/>
        <geom class="visual" type="sphere" size="0.018"/>
        <body name="RL_thigh">
          <joint name="RL_hip" class="hip"/>
          <geom name="RL_thigh" class="collision" type="capsule" size="0.014" fromto="0 0 0 0 0 -0.07" mass="0.06"/>
          <geom class="visual" size="0.016" fromto="0 0 0 0 0 -0.07"/>
          <body name="RL_shank" pos="0 0 -0.07">
            <joint name="RL_knee" class="knee_rear"/>
            <geom name="RL_shank" class="collision" type="capsule" size="0.01" fromto="0 0 0 0 0 -0.06" mass="0.035"/>
            <geom class="visual" size="0.012" fromto="0 0 0 0 0 -0.065" material="dark"/>
            <geom name="RL_foot" class="foot" pos="0 0 -0.075" mass="0.005"/>
            <site name="RL_foot" pos="0 0 -0.075"/>
          </body>
        </body>
      </body>
      <body name="RR_hip" pos="-0.075 -0.055 -0.02">
        <inertial pos="0 0 0" mass="0.02" diaginertia="4e-6 4e-6 4e-6"/>
        <joint name="RR_abduction" class="abduction"/>
        <geom class="visual" type="sphere" size="0.018"/>
        <body name="RR_thigh">
          <joint name="RR_hip" class="hip"/>
          <geom name="RR_thigh" class="collision" type="capsule" size="0.014" fromto="0 0 0 0 0 -0.07" mass="0.06"/>
          <geom class="visual" size="0.016" fromto="0 0 0 0 0 -0.07"/>
          <body name="RR_shank" pos="0 0 -0.07">
            <joint name="RR_knee" class="knee_rear"/>
            <geom name="RR_shank" class="collision" type="capsule" size="0.01" fromto="0 0 0 0 0 -0.06" mass="0.035"/>
            <geom class="visual" size="0.012" fromto="0 0 0 0 0 -0.065" material="dark"/>
            <geom name="RR_foot" class="foot" pos="0 0 -0.075" mass="0.005"/>
            <site name="RR_foot" pos="0 0 -0.075"/>
          </body>
        </body>
      </body>

      <!-- head: neck tilt at the front of the torso, then head pan, then head tilt -->
      <body name="neck" pos="0.085 0 0.03">
        <joint name="neck_tilt" class="neck_tilt"/>
        <geom name="neck_collision" class="collision" type="capsule" size="0.012" fromto="0 0 0 0.01 0 0.04" mass="0.04"/>
        <geom class="visual" size="0.014" fromto="0 0 0 0.01 0 0.04" material="dark"/>
        <body name="head_pan" pos="0.01 0 0.045">
          <joint name="head_pan" class="head_pan"/>
          <inertial pos="0 0 0" mass="0.01" diaginertia="1e-6 1e-6 1e-6"/>
          <body name="head" pos="0 0 0">
            <joint name="head_tilt" class="head_tilt"/>
            <geom name="head_collision" class="collision" type="box" size="0.045 0.035 0.03" pos="0.035 0 0.01" mass="0.13"/>
            <geom name="head_visual" class="visual" type="ellipsoid" size="0.05 0.038 0.034" pos="0.035 0 0.01"/>
            <geom name="muzzle" class="visual" type="box" size="0.012 0.02 0.012" pos="0.085 0 -0.004" material="dark"/>
            <!-- camera looks along head +x with head +z up; fovy is MuJoCo's VERTICAL field of view -->
            <camera name="head_camera" pos="0.098 0 0.008" xyaxes="0 -1 0 0 0 1" fovy="45.2" resolution="208 160"/>
            <site name="ir_near" pos="0.098 0 -0.006" zaxis="1 0 0"/>
            <site name="ir_far" pos="0.098 0 0.0" zaxis="1 0 0"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <contact>
    <exclude body1="torso" body2="FL_thigh"/>
    <exclude body1="torso" body2="FR_thigh"/>
    <exclude body1="torso" body2="RL_thigh"/>
    <exclude body1="torso" body2="RR_thigh"/>
    <exclude body1="torso" body2="FL_shank"/>
    <exclude body1="torso" body2="FR_shank"/>
    <exclude body1="torso" body2="RL_shank"/>
    <exclude body1="torso" body2="RR_shank"/>
    <exclude body1="torso" body2="head"/>
    <exclude body1="neck" body2="head"/>
  </contact>

  <actuator>
    <position name="FL_abduction" joint="FL_abduction" class="abduction"/>
    <position name="FL_hip" joint="FL_hip" class="hip"/>
    <position name="FL_knee" joint="FL_knee" class="knee_front"/>
    <position name="FR_abduction" joint="FR_abduction" class="abduction"/>
    <position name="FR_hip" joint="FR_hip" class="hip"/>
    <position name="FR_knee" joint="FR_knee" class="knee_front"/>
    <position name="RL_abduction" joint="RL_abduction" class="abduction"/>
    <position name="RL_hip" joint="RL_hip" class="hip"/>
    <position name="RL_knee" joint="RL_knee" class="knee_rear"/>
    <position name="RR_abduction" joint="RR_abduction" class="abduction"/>
    <position name="RR_hip" joint="RR_hip" class="hip"/>
    <position name="RR_knee" joint="RR_knee" class="knee_rear"/>
    <position name="neck_tilt" joint="neck_tilt" class="neck_tilt"/>
    <position name="head_pan" joint="head_pan" class="head_pan"/>
    <position name="head_tilt" joint="head_tilt" class="head_tilt"/>
  </actuator>

  <sensor>
    <framequat name="imu_quat" objtype="site" objname="imu"/>
    <gyro name="imu_gyro" site="imu" noise="0.005"/>
    <accelerometer name="imu_accel" site="imu" noise="0.05"/>
    <!-- MuJoCo does not apply `noise`; aibo.py adds it (and the near/far validity limits). -->
    <rangefinder name="ir_near" site="ir_near" cutoff="0.5" noise="0.005"/>
    <rangefinder name="ir_far" site="ir_far" cutoff="1.5" noise="0.02"/>
  </sensor>
  <keyframe>
    <!-- standing: feet straight below the hips (mjpatrol.locomotion.legs.home_angles) -->
    <key name="home" qpos="0 0 0.135 1 0 0 0  0 0.8156 -1.5628  0 0.8156 -1.5628  0 -0.8156 1.5628  0 -0.8156 1.5628  0 0 0"
         ctrl="0 0.8156 -1.5628  0 0.8156 -1.5628  0 -0.8156 1.5628  0 -0.8156 1.5628  0 0 0"/>
  </keyframe>
</mujoco>
