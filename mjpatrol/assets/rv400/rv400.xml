<!--
  RV-400-like round vacuum-cleaning robot (Friendly Robotics RV-400, dissertation Ch. 8).
  Menagerie style: this file describes only the robot; scene.xml adds floor and light.
  Every number is documented in docs/wheeled-robot.md.

  Frame: origin on the ground under the centre, +x forward, +y left, +z up.
  Differential drive: two driven wheels on the y axis (track 0.23 m, radius 0.035 m), and
  a frictionless front ball caster (the battery keeps the centre of mass ahead of the axle)
  and a raised rear ball as a tip-over stop.
  Visual geoms: class "visual" (group 2, no contact). Collision geoms: class "collision"
  (group 3). Contact bits: 1 = ground contact (wheels, casters <-> floor), 2 = bodies
  (chassis <-> walls, fence boxes, other robots). Own geoms never touch each other.
-->
<mujoco model="rv400">
  <compiler angle="radian" autolimits="true"/>
  <option integrator="implicitfast"/>

  <default>
    <default class="rv400">
      <default class="visual">
        <geom group="2" contype="0" conaffinity="0" density="0"/>
      </default>
      <default class="collision">
        <geom group="3"/>
        <default class="chassis">
          <geom contype="2" conaffinity="2" condim="3" friction="0.3"/>
        </default>
        <default class="wheel">
          <!-- a sphere rolls on any slope with one contact point; the tyre is rubber -->
          <geom type="sphere" size="0.035" contype="1" conaffinity="0" condim="3"
                friction="1.0 0.005 0.0001" mass="0.1"/>
        </default>
        <default class="caster">
          <geom type="sphere" size="0.0125" contype="1" conaffinity="0" condim="1"
                priority="1" mass="0.02"/>
        </default>
      </default>
      <default class="wheel_joint">
        <!-- armature: rotor inertia seen at the wheel; light wheels need it to be stable -->
        <joint type="hinge" axis="0 1 0" armature="0.002" damping="0.0002"/>
      </default>
      <default class="drive">
        <!-- DC motor: torque = kv (omega_cmd - omega), clipped to the stall torque -->
        <velocity kv="0.12" ctrlrange="-12 12" forcerange="-0.25 0.25"/>
      </default>
      <default class="sonar">
        <site type="sphere" size="0.008" rgba="0.9 0.9 0.2 1" group="4"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="base" childclass="rv400">
      <freejoint name="root"/>
      <site name="imu" pos="0 0 0.05"/>
      <!-- chassis: 0.35 m across, 0.01..0.10 m high; 2.2 kg shell + 0.8 kg battery ahead of
           the axle, so the robot rests on its two wheels and the front caster (3 points:
           every wheel keeps ground contact on uneven terrain) -->
      <geom name="chassis" class="chassis" type="cylinder" size="0.175 0.045" pos="0 0 0.055"
            mass="2.2"/>
      <geom name="battery" class="collision" type="box" size="0.03 0.08 0.015"
            pos="0.08 0 0.03" mass="0.8" contype="0" conaffinity="0"/>
      <geom name="chassis_visual" class="visual" type="cylinder" size="0.175 0.045"
            pos="0 0 0.055" rgba="0.85 0.85 0.88 1"/>
      <geom name="bumper_visual" class="visual" type="cylinder" size="0.177 0.012"
            pos="0 0 0.035" rgba="0.25 0.25 0.28 1"/>
      <!-- the coloured top marker (its colour is set per robot) and a heading arrow -->
      <geom name="marker" class="visual" type="cylinder" size="0.09 0.004" pos="0 0 0.1"
            rgba="0.9 0.2 0.2 1"/>
      <geom name="heading_visual" class="visual" type="box" size="0.05 0.012 0.005"
            pos="0.11 0 0.1" rgba="0.1 0.1 0.1 1"/>
      <geom name="front_caster" class="caster" pos="0.13 0 0.0125"/>
      <!-- the rear ball sits 8 mm up: a tip-over stop, touching only when the robot pitches
           back (steep uphill, hard braking) -->
      <geom name="rear_caster" class="caster" pos="-0.13 0 0.0205"/>
      <body name="left_wheel" pos="0 0.115 0.035">
        <joint name="left_wheel" class="wheel_joint"/>
        <geom name="left_wheel" class="wheel"/>
        <geom name="left_wheel_visual" class="visual" type="cylinder" size="0.035 0.01"
              zaxis="0 1 0" rgba="0.1 0.1 0.1 1"/>
      </body>
      <body name="right_wheel" pos="0 -0.115 0.035">
        <joint name="right_wheel" class="wheel_joint"/>
        <geom name="right_wheel" class="wheel"/>
        <geom name="right_wheel_visual" class="visual" type="cylinder" size="0.035 0.01"
              zaxis="0 1 0" rgba="0.1 0.1 0.1 1"/>
      </body>
      <!-- 8 sonars on the rim, 0.08 m high, facing forward and sideways (angles from +x) -->
      <site name="sonar_l90" class="sonar" pos="0 0.17 0.08" zaxis="0 1 0"/>
      <site name="sonar_l60" class="sonar" pos="0.085 0.1472 0.08" zaxis="0.5 0.866 0"/>
      <site name="sonar_l35" class="sonar" pos="0.1393 0.0975 0.08" zaxis="0.8192 0.5736 0"/>
      <site name="sonar_l10" class="sonar" pos="0.1674 0.0295 0.08" zaxis="0.9848 0.1736 0"/>
      <site name="sonar_r10" class="sonar" pos="0.1674 -0.0295 0.08" zaxis="0.9848 -0.1736 0"/>
      <site name="sonar_r35" class="sonar" pos="0.1393 -0.0975 0.08" zaxis="0.8192 -0.5736 0"/>
      <site name="sonar_r60" class="sonar" pos="0.085 -0.1472 0.08" zaxis="0.5 -0.866 0"/>
      <site name="sonar_r90" class="sonar" pos="0 -0.17 0.08" zaxis="0 -1 0"/>
    </body>
  </worldbody>

  <actuator>
    <velocity name="left_wheel" class="drive" joint="left_wheel"/>
    <velocity name="right_wheel" class="drive" joint="right_wheel"/>
  </actuator>

  <sensor>
    <!-- cutoff = the sonar's maximum range; MuJoCo returns -1 when nothing is hit -->
    <rangefinder name="sonar_l90" site="sonar_l90" cutoff="1.0"/>
    <rangefinder name="sonar_l60" site="sonar_l60" cutoff="1.0"/>
    <rangefinder name="sonar_l35" site="sonar_l35" cutoff="1.0"/>
    <rangefinder name="sonar_l10" site="sonar_l10" cutoff="1.0"/>
    <rangefinder name="sonar_r10" site="sonar_r10" cutoff="1.0"/>
    <rangefinder name="sonar_r35" site="sonar_r35" cutoff="1.0"/>
    <rangefinder name="sonar_r60" site="sonar_r60" cutoff="1.0"/>
    <rangefinder name="sonar_r90" site="sonar_r90" cutoff="1.0"/>
    <jointpos name="left_encoder" joint="left_wheel"/>
    <jointpos name="right_encoder" joint="right_wheel"/>
    <framepos name="position" objtype="site" objname="imu"/>
    <framequat name="orientation" objtype="site" objname="imu"/>
  </sensor>

  <keyframe>
    <key name="home" qpos="0 0 0 1 0 0 0 0 0"/>
  </keyframe>
</mujoco>
