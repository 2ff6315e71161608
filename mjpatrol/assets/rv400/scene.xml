<!-- A floor and a light for viewing rv400.xml alone (Menagerie style). -->
<mujoco model="rv400 scene">
  <include file="rv400.xml"/>
  <option timestep="0.004"/>
  <statistic center="0 0 0.05" extent="0.6"/>
  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="120" elevation="-25"/>
  </visual>
  <asset>
    <texture type="2d" name="groundplane" builtin="checker" mark="edge" rgb1="0.6 0.6 0.6"
             rgb2="0.55 0.55 0.55" markrgb="0.3 0.3 0.3" width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="4 4"/>
  </asset>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" directional="true"/>
    <geom name="floor" size="0 0 0.05" type="plane" material="groundplane" contype="1"
          conaffinity="1"/>
  </worldbody>
</mujoco>
