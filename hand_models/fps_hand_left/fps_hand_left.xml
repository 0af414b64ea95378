<?xml version="1.0" encoding="utf-8"?>
<mujoco model="fps_hand_left">
  <!-- Generated from hand.toml by `handmap models build fps_hand_left`: do not edit, regenerate. -->
  <compiler angle="radian" meshdir="assets" autolimits="true" />
  <option timestep="0.001" integrator="implicitfast" />
  <default>
    <default class="fps_hand_left">
      <joint axis="0 0 1" armature="0.0003" solreflimit="0.002 1" />
      <site size="0.003" group="4" rgba="0.9 0.15 0.15 1.0" />
      <default class="visual">
        <geom type="mesh" contype="0" conaffinity="0" group="2" />
      </default>
      <default class="axle">
        <geom type="cylinder" contype="0" conaffinity="0" group="2" />
      </default>
      <default class="collision">
        <geom type="capsule" group="3" contype="2" conaffinity="1" />
      </default>
    </default>
  </default>
  <asset>
    <material name="metal" rgba="0.7 0.72 0.75 1.0" specular="0.5" shininess="0.5" />
    <material name="dark" rgba="0.12 0.12 0.14 1.0" specular="0.5" shininess="0.5" />
    <mesh name="palm" file="palm.stl" />
    <mesh name="thumb_knuckle" file="thumb_knuckle.stl" />
    <mesh name="thumb_proximal" file="thumb_proximal.stl" />
    <mesh name="thumb_medial" file="thumb_medial.stl" />
    <mesh name="thumb_distal" file="thumb_distal.stl" />
    <mesh name="index_knuckle" file="index_knuckle.stl" />
    <mesh name="index_proximal" file="index_proximal.stl" />
    <mesh name="index_medial" file="index_medial.stl" />
    <mesh name="index_distal" file="index_distal.stl" />
    <mesh name="middle_knuckle" file="middle_knuckle.stl" />
    <mesh name="middle_proximal" file="middle_proximal.stl" />
    <mesh name="middle_medial" file="middle_medial.stl" />
    <mesh name="middle_distal" file="middle_distal.stl" />
    <mesh name="ring_knuckle" file="ring_knuckle.stl" />
    <mesh name="ring_proximal" file="ring_proximal.stl" />
    <mesh name="ring_medial" file="ring_medial.stl" />
    <mesh name="ring_distal" file="ring_distal.stl" />
    <mesh name="little_knuckle" file="little_knuckle.stl" />
    <mesh name="little_proximal" file="little_proximal.stl" />
    <mesh name="little_medial" file="little_medial.stl" />
    <mesh name="little_distal" file="little_distal.stl" />
  </asset>
  <worldbody>
    <body name="palm" childclass="fps_hand_left" pos="0.0 0.0 0.2" quat="0.0 1.0 0.0 0.0">
      <inertial pos="-0.0090362 0.0033146 0.0032162" mass="0.349652" fullinertia="0.000177634 0.000498873 0.000629716 -3.53e-06 4.581e-06 -1.1704e-05" />
      <geom class="visual" mesh="palm" material="metal" />
      <geom class="collision" type="mesh" mesh="palm" />
      <site name="palm_origin" />
      <body name="thumb_knuckle" pos="-0.02 0.032 0.015" quat="0.4938737715896355 -0.7957964256664973 -0.3360208135658847 0.09943218534647828" gravcomp="1">
        <inertial pos="0.005 0.0 0.0" mass="0.00493689" fullinertia="1.8227e-07 1.98001e-07 1.97992e-07 0.0 0.0 0.0" />
        <joint name="thumb_abd" range="-0.3490658503988659 0.3490658503988659" />
        <geom class="axle" size="0.00693 0.01134" material="dark" />
        <geom class="visual" mesh="thumb_knuckle" material="metal" />
        <site name="thumb_p1" />
        <body name="thumb_proximal" pos="0.01 0.0 0.0" quat="0.7071067811865476 0.7071067811865475 0.0 0.0" gravcomp="1">
          <inertial pos="0.0275 0.0 0.0" mass="0.0302922" fullinertia="1.8112e-06 1.07494e-05 1.07486e-05 0.0 0.0 0.0" />
          <joint name="thumb_mcp" range="-1.5707963267948966 1.5707963267948966" />
          <geom class="axle" size="0.00693 0.012375" material="dark" />
          <geom class="visual" mesh="thumb_proximal" material="metal" />
          <geom class="collision" size="0.0099" fromto="0.0 0.0 0.0 0.055 0.0 0.0" />
          <site name="thumb_p2" />
          <body name="thumb_medial" pos="0.055 0.0 0.0" gravcomp="1">
            <inertial pos="0.019 0.0 0.0" mass="0.0197231" fullinertia="1.05875e-06 3.87296e-06 3.87255e-06 0.0 0.0 0.0" />
            <joint name="thumb_pip" range="-0.6283185307179586 0.5410520681182421" />
            <geom class="axle" size="0.0065835 0.0117562" material="dark" />
            <geom class="visual" mesh="thumb_medial" material="metal" />
            <geom class="collision" size="0.009405" fromto="0.0 0.0 0.0 0.038 0.0 0.0" />
            <site name="thumb_p3" />
            <body name="thumb_distal" pos="0.038 0.0 0.0" gravcomp="1">
              <inertial pos="0.0109952 0.0 0.0" mass="0.0112564" fullinertia="5.3654e-07 1.04499e-06 1.04485e-06 0.0 0.0 0.0" />
              <joint name="thumb_dip" range="-1.5707963267948966 1.5707963267948966" />
              <geom class="axle" size="0.006237 0.0111375" material="dark" />
              <geom class="visual" mesh="thumb_distal" material="metal" />
              <geom class="collision" size="0.00891" fromto="0.0 0.0 0.0 0.01709 0.0 0.0" />
              <site name="thumb_p4" />
              <site name="thumb_p5" pos="0.026 0.0 0.0" />
            </body>
          </body>
        </body>
      </body>
      <body name="index_knuckle" pos="0.05 0.03 0.0" quat="0.0 1.0 0.0 0.0" gravcomp="1">
        <inertial pos="0.004 0.0 0.0" mass="0.0034288" fullinertia="1.04163e-07 1.04754e-07 1.04753e-07 0.0 0.0 0.0" />
        <joint name="index_abd" range="-0.3490658503988659 0.3490658503988659" />
        <geom class="axle" size="0.0063 0.01134" material="dark" />
        <geom class="visual" mesh="index_knuckle" material="metal" />
        <site name="index_p1" />
        <body name="index_proximal" pos="0.008 0.0 0.0" quat="0.7071067811865476 0.7071067811865475 0.0 0.0" gravcomp="1">
          <inertial pos="0.025 0.0 0.0" mass="0.022759" fullinertia="1.12462e-06 6.67454e-06 6.67404e-06 0.0 0.0 0.0" />
          <joint name="index_mcp" range="-1.5707963267948966 1.5707963267948966" />
          <geom class="axle" size="0.0063 0.01125" material="dark" />
          <geom class="visual" mesh="index_proximal" material="metal" />
          <geom class="collision" size="0.009" fromto="0.0 0.0 0.0 0.05 0.0 0.0" />
          <site name="index_p2" />
          <body name="index_medial" pos="0.05 0.0 0.0" gravcomp="1">
            <inertial pos="0.017 0.0 0.0" mass="0.0146206" fullinertia="6.4844e-07 2.31865e-06 2.3184e-06 0.0 0.0 0.0" />
            <joint name="index_pip" range="-0.6283185307179586 0.5410520681182421" />
            <geom class="axle" size="0.005985 0.0106875" material="dark" />
            <geom class="visual" mesh="index_medial" material="metal" />
            <geom class="collision" size="0.00855" fromto="0.0 0.0 0.0 0.034 0.0 0.0" />
            <site name="index_p3" />
            <body name="index_distal" pos="0.034 0.0 0.0" gravcomp="1">
              <inertial pos="0.0111775 0.0 0.0" mass="0.00922586" fullinertia="3.64427e-07 8.07155e-07 8.07044e-07 0.0 0.0 0.0" />
              <joint name="index_dip" range="-1.5707963267948966 1.5707963267948966" />
              <geom class="axle" size="0.00567 0.010125" material="dark" />
              <geom class="visual" mesh="index_distal" material="metal" />
              <geom class="collision" size="0.0081" fromto="0.0 0.0 0.0 0.0179 0.0 0.0" />
              <site name="index_p4" />
              <site name="index_p5" pos="0.026 0.0 0.0" />
            </body>
          </body>
        </body>
      </body>
      <body name="middle_knuckle" pos="0.054 0.01 0.0" quat="0.0 1.0 0.0 0.0" gravcomp="1">
        <inertial pos="0.004 0.0 0.0" mass="0.00412745" fullinertia="1.45857e-07 1.40672e-07 1.40675e-07 0.0 0.0 0.0" />
        <joint name="middle_abd" range="-0.3490658503988659 0.3490658503988659" />
        <geom class="axle" size="0.006804 0.01134" material="dark" />
        <geom class="visual" mesh="middle_knuckle" material="metal" />
        <site name="middle_p1" />
        <body name="middle_proximal" pos="0.008 0.0 0.0" quat="0.7071067811865476 0.7071067811865475 0.0 0.0" gravcomp="1">
          <inertial pos="0.027 0.0 0.0" mass="0.0286698" fullinertia="1.65243e-06 9.80706e-06 9.80632e-06 0.0 0.0 0.0" />
          <joint name="middle_mcp" range="-1.5707963267948966 1.5707963267948966" />
          <geom class="axle" size="0.006804 0.01215" material="dark" />
          <geom class="visual" mesh="middle_proximal" material="metal" />
          <geom class="collision" size="0.00972" fromto="0.0 0.0 0.0 0.054 0.0 0.0" />
          <site name="middle_p2" />
          <body name="middle_medial" pos="0.054 0.0 0.0" gravcomp="1">
            <inertial pos="0.018 0.0 0.0" mass="0.0181134" fullinertia="9.3668e-07 3.25644e-06 3.25608e-06 0.0 0.0 0.0" />
            <joint name="middle_pip" range="-0.6283185307179586 0.5410520681182421" />
            <geom class="axle" size="0.0064638 0.0115425" material="dark" />
            <geom class="visual" mesh="middle_medial" material="metal" />
            <geom class="collision" size="0.009234" fromto="0.0 0.0 0.0 0.036 0.0 0.0" />
            <site name="middle_p3" />
            <body name="middle_distal" pos="0.036 0.0 0.0" gravcomp="1">
              <inertial pos="0.0115317 0.0 0.0" mass="0.0112122" fullinertia="5.1602e-07 1.08313e-06 1.08298e-06 0.0 0.0 0.0" />
              <joint name="middle_dip" range="-1.5707963267948966 1.5707963267948966" />
              <geom class="axle" size="0.0061236 0.010935" material="dark" />
              <geom class="visual" mesh="middle_distal" material="metal" />
              <geom class="collision" size="0.008748" fromto="0.0 0.0 0.0 0.018252 0.0 0.0" />
              <site name="middle_p4" />
              <site name="middle_p5" pos="0.027 0.0 0.0" />
            </body>
          </body>
        </body>
      </body>
      <body name="ring_knuckle" pos="0.05 -0.01 0.0" quat="0.0 1.0 0.0 0.0" gravcomp="1">
        <inertial pos="0.004 0.0 0.0" mass="0.0034288" fullinertia="1.04163e-07 1.04754e-07 1.04753e-07 0.0 0.0 0.0" />
        <joint name="ring_abd" range="-0.3490658503988659 0.3490658503988659" />
        <geom class="axle" size="0.0063 0.01134" material="dark" />
        <geom class="visual" mesh="ring_knuckle" material="metal" />
        <site name="ring_p1" />
        <body name="ring_proximal" pos="0.008 0.0 0.0" quat="0.7071067811865476 0.7071067811865475 0.0 0.0" gravcomp="1">
          <inertial pos="0.025 0.0 0.0" mass="0.022759" fullinertia="1.12462e-06 6.67454e-06 6.67404e-06 0.0 0.0 0.0" />
          <joint name="ring_mcp" range="-1.5707963267948966 1.5707963267948966" />
          <geom class="axle" size="0.0063 0.01125" material="dark" />
          <geom class="visual" mesh="ring_proximal" material="metal" />
          <geom class="collision" size="0.009" fromto="0.0 0.0 0.0 0.05 0.0 0.0" />
          <site name="ring_p2" />
          <body name="ring_medial" pos="0.05 0.0 0.0" gravcomp="1">
            <inertial pos="0.017 0.0 0.0" mass="0.0146206" fullinertia="6.4844e-07 2.31865e-06 2.3184e-06 0.0 0.0 0.0" />
            <joint name="ring_pip" range="-0.6283185307179586 0.5410520681182421" />
            <geom class="axle" size="0.005985 0.0106875" material="dark" />
            <geom class="visual" mesh="ring_medial" material="metal" />
            <geom class="collision" size="0.00855" fromto="0.0 0.0 0.0 0.034 0.0 0.0" />
            <site name="ring_p3" />
            <body name="ring_distal" pos="0.034 0.0 0.0" gravcomp="1">
              <inertial pos="0.0111775 0.0 0.0" mass="0.00922586" fullinertia="3.64427e-07 8.07155e-07 8.07044e-07 0.0 0.0 0.0" />
              <joint name="ring_dip" range="-1.5707963267948966 1.5707963267948966" />
              <geom class="axle" size="0.00567 0.010125" material="dark" />
              <geom class="visual" mesh="ring_distal" material="metal" />
              <geom class="collision" size="0.0081" fromto="0.0 0.0 0.0 0.0179 0.0 0.0" />
              <site name="ring_p4" />
              <site name="ring_p5" pos="0.026 0.0 0.0" />
            </body>
          </body>
        </body>
      </body>
      <body name="little_knuckle" pos="0.044 -0.03 0.0" quat="0.0 1.0 0.0 0.0" gravcomp="1">
        <inertial pos="0.004 0.0 0.0" mass="0.00252771" fullinertia="5.9727e-08 6.4882e-08 6.48788e-08 0.0 0.0 0.0" />
        <joint name="little_abd" range="-0.3490658503988659 0.3490658503988659" />
        <geom class="axle" size="0.005544 0.01134" material="dark" />
        <geom class="visual" mesh="little_knuckle" material="metal" />
        <site name="little_p1" />
        <body name="little_proximal" pos="0.008 0.0 0.0" quat="0.7071067811865476 0.7071067811865475 0.0 0.0" gravcomp="1">
          <inertial pos="0.022 0.0 0.0" mass="0.0155096" fullinertia="5.935e-07 3.52236e-06 3.5221e-06 0.0 0.0 0.0" />
          <joint name="little_mcp" range="-1.5707963267948966 1.5707963267948966" />
          <geom class="axle" size="0.005544 0.0099" material="dark" />
          <geom class="visual" mesh="little_proximal" material="metal" />
          <geom class="collision" size="0.00792" fromto="0.0 0.0 0.0 0.044 0.0 0.0" />
          <site name="little_p2" />
          <body name="little_medial" pos="0.044 0.0 0.0" gravcomp="1">
            <inertial pos="0.015 0.0 0.0" mass="0.00998596" fullinertia="3.4299e-07 1.23112e-06 1.23098e-06 0.0 0.0 0.0" />
            <joint name="little_pip" range="-0.6283185307179586 0.5410520681182421" />
            <geom class="axle" size="0.0052668 0.009405" material="dark" />
            <geom class="visual" mesh="little_medial" material="metal" />
            <geom class="collision" size="0.007524" fromto="0.0 0.0 0.0 0.03 0.0 0.0" />
            <site name="little_p3" />
            <body name="little_distal" pos="0.03 0.0 0.0" gravcomp="1">
              <inertial pos="0.0103962 0.0 0.0" mass="0.00656925" fullinertia="2.01206e-07 4.76502e-07 4.76438e-07 0.0 0.0 0.0" />
              <joint name="little_dip" range="-1.5707963267948966 1.5707963267948966" />
              <geom class="axle" size="0.0049896 0.00891" material="dark" />
              <geom class="visual" mesh="little_distal" material="metal" />
              <geom class="collision" size="0.007128" fromto="0.0 0.0 0.0 0.016872 0.0 0.0" />
              <site name="little_p4" />
              <site name="little_p5" pos="0.024 0.0 0.0" />
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position class="fps_hand_left" name="thumb_abd" joint="thumb_abd" ctrlrange="-0.3490658503988659 0.3490658503988659" kp="4.12179" kv="0.123654" />
    <position class="fps_hand_left" name="thumb_mcp" joint="thumb_mcp" ctrlrange="-1.5707963267948966 1.5707963267948966" kp="3.63722" kv="0.109117" />
    <position class="fps_hand_left" name="thumb_pip" joint="thumb_pip" ctrlrange="-0.6283185307179586 0.5410520681182421" kp="2.16998" kv="0.0650993" />
    <position class="fps_hand_left" name="thumb_dip" joint="thumb_dip" ctrlrange="-1.5707963267948966 1.5707963267948966" kp="1.9354" kv="0.0580619" />
    <position class="fps_hand_left" name="index_abd" joint="index_abd" ctrlrange="-0.3490658503988659 0.3490658503988659" kp="3.29728" kv="0.0989184" />
    <position class="fps_hand_left" name="index_mcp" joint="index_mcp" ctrlrange="-1.5707963267948966 1.5707963267948966" kp="3.02868" kv="0.0908603" />
    <position class="fps_hand_left" name="index_pip" joint="index_pip" ctrlrange="-0.6283185307179586 0.5410520681182421" kp="2.08756" kv="0.0626267" />
    <position class="fps_hand_left" name="index_dip" joint="index_dip" ctrlrange="-1.5707963267948966 1.5707963267948966" kp="1.93254" kv="0.0579763" />
    <position class="fps_hand_left" name="middle_abd" joint="middle_abd" ctrlrange="-0.3490658503988659 0.3490658503988659" kp="3.83945" kv="0.115184" />
    <position class="fps_hand_left" name="middle_mcp" joint="middle_mcp" ctrlrange="-1.5707963267948966 1.5707963267948966" kp="3.48498" kv="0.104549" />
    <position class="fps_hand_left" name="middle_pip" joint="middle_pip" ctrlrange="-0.6283185307179586 0.5410520681182421" kp="2.14745" kv="0.0644235" />
    <position class="fps_hand_left" name="middle_dip" joint="middle_dip" ctrlrange="-1.5707963267948966 1.5707963267948966" kp="1.93647" kv="0.0580942" />
    <position class="fps_hand_left" name="ring_abd" joint="ring_abd" ctrlrange="-0.3490658503988659 0.3490658503988659" kp="3.29728" kv="0.0989184" />
    <position class="fps_hand_left" name="ring_mcp" joint="ring_mcp" ctrlrange="-1.5707963267948966 1.5707963267948966" kp="3.02868" kv="0.0908603" />
    <position class="fps_hand_left" name="ring_pip" joint="ring_pip" ctrlrange="-0.6283185307179586 0.5410520681182421" kp="2.08756" kv="0.0626267" />
    <position class="fps_hand_left" name="ring_dip" joint="ring_dip" ctrlrange="-1.5707963267948966 1.5707963267948966" kp="1.93254" kv="0.0579763" />
    <position class="fps_hand_left" name="little_abd" joint="little_abd" ctrlrange="-0.3490658503988659 0.3490658503988659" kp="2.6893" kv="0.080679" />
    <position class="fps_hand_left" name="little_mcp" joint="little_mcp" ctrlrange="-1.5707963267948966 1.5707963267948966" kp="2.52344" kv="0.0757033" />
    <position class="fps_hand_left" name="little_pip" joint="little_pip" ctrlrange="-0.6283185307179586 0.5410520681182421" kp="2.01392" kv="0.0604175" />
    <position class="fps_hand_left" name="little_dip" joint="little_dip" ctrlrange="-1.5707963267948966 1.5707963267948966" kp="1.92759" kv="0.0578278" />
  </actuator>
</mujoco>
