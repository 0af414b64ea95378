<?xml version="1.0" encoding="utf-8"?>
<mujoco model="fps_hand_left scene">
  <!-- Generated from hand.toml by `handmap models build fps_hand_left`: do not edit, regenerate. -->
  <include file="fps_hand_left.xml" />
  <statistic center="0.06 0 0.15" extent="0.35" />
  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0" />
    <rgba haze="0.15 0.25 0.35 1" />
    <global azimuth="150" elevation="-25" offwidth="1280" offheight="960" />
  </visual>
  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.3 0.5 0.7" rgb2="0 0 0" width="256" height="1536" />
    <texture type="2d" name="groundplane" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4" rgb2="0.1 0.2 0.3" markrgb="0.8 0.8 0.8" width="300" height="300" />
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="5 5" reflectance="0.2" />
  </asset>
  <worldbody>
    <light pos="0 0 1.5" dir="0 0 -1" directional="true" />
    <geom name="floor" size="0 0 0.05" type="plane" material="groundplane" />
    <camera name="closeup" mode="targetbody" target="palm" pos="0.32 0.3 0.32" />
    <geom name="table" type="box" pos="0.1 0 0.035" size="0.09 0.12 0.035" rgba="0.45 0.35 0.25 1" />
    <body name="ball" pos="0.1 0 0.105">
      <freejoint name="ball" />
      <geom name="ball" type="sphere" size="0.035" mass="0.05" rgba="0.85 0.3 0.2 1" />
    </body>
    <body name="cylinder" pos="0.12 -0.08 0.11">
      <freejoint name="cylinder" />
      <geom name="cylinder" type="cylinder" size="0.018 0.04" mass="0.08" rgba="0.2 0.5 0.8 1" />
    </body>
  </worldbody>
</mujoco>
