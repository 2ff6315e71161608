<!-- One quadruped on the floor, for `python -m mujoco.viewer --mjcf assets/aibo/scene.xml`. -->
<mujoco model="aibo_scene">
  <include file="aibo.xml"/>
  <include file="floor.xml"/>
</mujoco>
