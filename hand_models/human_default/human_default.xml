<?xml version="1.0" encoding="utf-8"?>
<mujoco model="human_default">
  <!-- Generated from hand.toml by `handmap models build human_default`: do not edit, regenerate. -->
  <compiler angle="radian" meshdir="assets" autolimits="true" />
  <option timestep="0.001" integrator="implicitfast" />
  <default>
    <default class="human_default">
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
    <material name="skin" rgba="0.89 0.71 0.6 1.0" specular="0.5" shininess="0.5" />
    <mesh name="palm" file="palm.stl" />
    <mesh name="thumb_proximal" file="thumb_proximal.stl" />
    <mesh name="thumb_medial" file="thumb_medial.stl" />
    <mesh name="thumb_distal" file="thumb_distal.stl" />
    <mesh name="index_proximal" file="index_proximal.stl" />
    <mesh name="index_medial" file="index_medial.stl" />
    <mesh name="index_distal" file="index_distal.stl" />
    <mesh name="middle_proximal" file="middle_proximal.stl" />
    <mesh name="middle_medial" file="middle_medial.stl" />
    <mesh name="middle_distal" file="middle_distal.stl" />
    <mesh name="ring_proximal" file="ring_proximal.stl" />
    <mesh name="ring_medial" file="ring_medial.stl" />
    <mesh name="ring_distal" file="ring_distal.stl" />
    <mesh name="little_proximal" file="little_proximal.stl" />
    <mesh name="little_medial" file="little_medial.stl" />
    <mesh name="little_distal" file="little_distal.stl" />
  </asset>
  <worldbody>
    <body name="palm" childclass="human_default" pos="0.0 0.0 0.2" quat="0.0 1.0 0.0 0.0">
      <inertial pos="-0.0068381 -0.0027945 0.0024913" mass="0.18428" fullinertia="7.5051e-05 0.000138131 0.000189659 2.129e-06 3.617e-06 3.236e-06" />
      <geom class="visual" mesh="palm" material="skin" />
      <geom class="collision" type="mesh" mesh="palm" />
      <site name="palm_origin" />
      <body name="thumb_knuckle" pos="-0.028 -0.022 0.012" quat="0.79925205809303 -0.5067703673777381 0.04125940105679168 -0.3204334629939933" gravcomp="1">
        <inertial pos="0.0 0.0 0.0" mass="0.000420714" fullinertia="3.41233e-09 3.41233e-09 3.41233e-09 0.0 0.0 0.0" />
        <joint name="thumb_abd" range="-0.5235987755982988 0.5235987755982988" />
        <site name="thumb_p1" />
        <body name="thumb_proximal" pos="0.0 0.0 0.0" quat="0.7071067811865476 -0.7071067811865475 0.0 0.0" gravcomp="1">
          <inertial pos="0.0218749 0.0 0.0" mass="0.014281" fullinertia="4.8799e-07 4.34846e-06 4.34614e-06 0.0 0.0 0.0" />
          <joint name="thumb_mcp" range="-1.5707963267948966 0.3490658503988659" />
          <geom class="visual" mesh="thumb_proximal" material="skin" />
          <geom class="collision" size="0.0084656" fromto="0.0 0.0 0.0 0.0474 0.0 0.0" />
          <site name="thumb_p2" />
          <body name="thumb_medial" pos="0.0474 0.0 0.0" gravcomp="1">
            <inertial pos="0.0170767 0.0 0.0" mass="0.00890707" fullinertia="2.3615e-07 1.76218e-06 1.76111e-06 0.0 0.0 0.0" />
            <joint name="thumb_pip" range="-1.7453292519943295 0.0" />
            <geom class="visual" mesh="thumb_medial" material="skin" />
            <geom class="collision" size="0.007475" fromto="0.0 0.0 0.0 0.037 0.0 0.0" />
            <site name="thumb_p3" />
            <body name="thumb_distal" pos="0.037 0.0 0.0" gravcomp="1">
              <inertial pos="0.0108294 0.0 0.0" mass="0.00489311" fullinertia="1.01736e-07 4.8691e-07 4.86524e-07 0.0 0.0 0.0" />
              <joint name="thumb_dip" range="-1.2217304763960306 0.5235987755982988" />
              <geom class="visual" mesh="thumb_distal" material="skin" />
              <geom class="collision" size="0.0066644" fromto="0.0 0.0 0.0 0.0232356 0.0 0.0" />
              <site name="thumb_p4" />
              <site name="thumb_p5" pos="0.0299 0.0 0.0" />
            </body>
          </body>
        </body>
      </body>
      <body name="index_knuckle" pos="0.033 -0.027 0.0" gravcomp="1">
        <inertial pos="0.0 0.0 0.0" mass="0.000496781" fullinertia="4.5014e-09 4.5014e-09 4.5014e-09 0.0 0.0 0.0" />
        <joint name="index_abd" range="-0.5235987755982988 0.5235987755982988" />
        <site name="index_p1" />
        <body name="index_proximal" pos="0.0 0.0 0.0" quat="0.7071067811865476 -0.7071067811865475 0.0 0.0" gravcomp="1">
          <inertial pos="0.023121 0.0 0.0" mass="0.016863" fullinertia="6.4373e-07 5.7363e-06 5.73324e-06 0.0 0.0 0.0" />
          <joint name="index_mcp" range="-1.5707963267948966 0.3490658503988659" />
          <geom class="visual" mesh="index_proximal" material="skin" />
          <geom class="collision" size="0.0089479" fromto="0.0 0.0 0.0 0.0501 0.0 0.0" />
          <site name="index_p2" />
          <body name="index_medial" pos="0.0501 0.0 0.0" gravcomp="1">
            <inertial pos="0.012241 0.0 0.0" mass="0.00795495" fullinertia="2.3266e-07 1.06255e-06 1.06175e-06 0.0 0.0 0.0" />
            <joint name="index_pip" range="-1.7453292519943295 0.0" />
            <geom class="visual" mesh="index_medial" material="skin" />
            <geom class="collision" size="0.0079008" fromto="0.0 0.0 0.0 0.027 0.0 0.0" />
            <site name="index_p3" />
            <body name="index_distal" pos="0.027 0.0 0.0" gravcomp="1">
              <inertial pos="0.0050392 0.0 0.0" mass="0.00354023" fullinertia="7.9535e-08 1.76694e-07 1.76613e-07 0.0 0.0 0.0" />
              <joint name="index_dip" range="-1.2217304763960306 0.5235987755982988" />
              <geom class="visual" mesh="index_distal" material="skin" />
              <geom class="collision" size="0.0070441" fromto="0.0 0.0 0.0 0.0112559 0.0 0.0" />
              <site name="index_p4" />
              <site name="index_p5" pos="0.0183 0.0 0.0" />
            </body>
          </body>
        </body>
      </body>
      <body name="middle_knuckle" pos="0.035 -0.009 0.0" gravcomp="1">
        <inertial pos="0.0 0.0 0.0" mass="0.000568389" fullinertia="5.63399e-09 5.63399e-09 5.63399e-09 0.0 0.0 0.0" />
        <joint name="middle_abd" range="-0.5235987755982988 0.5235987755982988" />
        <site name="middle_p1" />
        <body name="middle_proximal" pos="0.0 0.0 0.0" quat="0.7071067811865476 -0.7071067811865475 0.0 0.0" gravcomp="1">
          <inertial pos="0.0241824 0.0 0.0" mass="0.0192938" fullinertia="8.057e-07 7.17963e-06 7.1758e-06 0.0 0.0 0.0" />
          <joint name="middle_mcp" range="-1.5707963267948966 0.3490658503988659" />
          <geom class="visual" mesh="middle_proximal" material="skin" />
          <geom class="collision" size="0.0093586" fromto="0.0 0.0 0.0 0.0524 0.0 0.0" />
          <site name="middle_p2" />
          <body name="middle_medial" pos="0.052399999999999995 0.0 0.0" gravcomp="1">
            <inertial pos="0.0146548 0.0 0.0" mass="0.00999546" fullinertia="3.213e-07 1.72395e-06 1.72271e-06 0.0 0.0 0.0" />
            <joint name="middle_pip" range="-1.7453292519943295 0.0" />
            <geom class="visual" mesh="middle_medial" material="skin" />
            <geom class="collision" size="0.0082635" fromto="0.0 0.0 0.0 0.0321 0.0 0.0" />
            <site name="middle_p3" />
            <body name="middle_distal" pos="0.032100000000000004 0.0 0.0" gravcomp="1">
              <inertial pos="0.0058771 0.0 0.0" mass="0.00428235" fullinertia="1.05743e-07 2.54222e-07 2.54071e-07 0.0 0.0 0.0" />
              <joint name="middle_dip" range="-1.2217304763960306 0.5235987755982988" />
              <geom class="visual" mesh="middle_distal" material="skin" />
              <geom class="collision" size="0.0073674" fromto="0.0 0.0 0.0 0.0130326 0.0 0.0" />
              <site name="middle_p4" />
              <site name="middle_p5" pos="0.020399999999999998 0.0 0.0" />
            </body>
          </body>
        </body>
      </body>
      <body name="ring_knuckle" pos="0.032 0.009 0.0" gravcomp="1">
        <inertial pos="0.0 0.0 0.0" mass="0.000464772" fullinertia="4.02847e-09 4.02847e-09 4.02847e-09 0.0 0.0 0.0" />
        <joint name="ring_abd" range="-0.5235987755982988 0.5235987755982988" />
        <site name="ring_p1" />
        <body name="ring_proximal" pos="0.0 0.0 0.0" quat="0.7071067811865476 -0.7071067811865475 0.0 0.0" gravcomp="1">
          <inertial pos="0.0226133 0.0 0.0" mass="0.0157765" fullinertia="5.761e-07 5.13363e-06 5.1309e-06 0.0 0.0 0.0" />
          <joint name="ring_mcp" range="-1.5707963267948966 0.3490658503988659" />
          <geom class="visual" mesh="ring_proximal" material="skin" />
          <geom class="collision" size="0.0087514" fromto="0.0 0.0 0.0 0.049 0.0 0.0" />
          <site name="ring_p2" />
          <body name="ring_medial" pos="0.049 0.0 0.0" gravcomp="1">
            <inertial pos="0.0142714 0.0 0.0" mass="0.00841275" fullinertia="2.3679e-07 1.33625e-06 1.33532e-06 0.0 0.0 0.0" />
            <joint name="ring_pip" range="-1.7453292519943295 0.0" />
            <geom class="visual" mesh="ring_medial" material="skin" />
            <geom class="collision" size="0.0077273" fromto="0.0 0.0 0.0 0.0312 0.0 0.0" />
            <site name="ring_p3" />
            <body name="ring_distal" pos="0.0312 0.0 0.0" gravcomp="1">
              <inertial pos="0.0060367 0.0 0.0" mass="0.00368248" fullinertia="7.9835e-08 2.06572e-07 2.06431e-07 0.0 0.0 0.0" />
              <joint name="ring_dip" range="-1.2217304763960306 0.5235987755982988" />
              <geom class="visual" mesh="ring_distal" material="skin" />
              <geom class="collision" size="0.0068894" fromto="0.0 0.0 0.0 0.0133106 0.0 0.0" />
              <site name="ring_p4" />
              <site name="ring_p5" pos="0.0202 0.0 0.0" />
            </body>
          </body>
        </body>
      </body>
      <body name="little_knuckle" pos="0.025 0.025 0.0" gravcomp="1">
        <inertial pos="0.0 0.0 0.0" mass="0.000232542" fullinertia="1.2703e-09 1.2703e-09 1.2703e-09 0.0 0.0 0.0" />
        <joint name="little_abd" range="-0.5235987755982988 0.5235987755982988" />
        <site name="little_p1" />
        <body name="little_proximal" pos="0.0 0.0 0.0" quat="0.7071067811865476 -0.7071067811865475 0.0 0.0" gravcomp="1">
          <inertial pos="0.0179522 0.0 0.0" mass="0.00789355" fullinertia="1.8166e-07 1.6188e-06 1.61794e-06 0.0 0.0 0.0" />
          <joint name="little_mcp" range="-1.5707963267948966 0.3490658503988659" />
          <geom class="visual" mesh="little_proximal" material="skin" />
          <geom class="collision" size="0.0069475" fromto="0.0 0.0 0.0 0.0389 0.0 0.0" />
          <site name="little_p2" />
          <body name="little_medial" pos="0.0389 0.0 0.0" gravcomp="1">
            <inertial pos="0.0100494 0.0 0.0" mass="0.00386863" fullinertia="6.8348e-08 3.33171e-07 3.32925e-07 0.0 0.0 0.0" />
            <joint name="little_pip" range="-1.7453292519943295 0.0" />
            <geom class="visual" mesh="little_medial" material="skin" />
            <geom class="collision" size="0.0061345" fromto="0.0 0.0 0.0 0.0221 0.0 0.0" />
            <site name="little_p3" />
            <body name="little_distal" pos="0.0221 0.0 0.0" gravcomp="1">
              <inertial pos="0.0055454 0.0 0.0" mass="0.00200103" fullinertia="2.75101e-08 8.06202e-08 8.05576e-08 0.0 0.0 0.0" />
              <joint name="little_dip" range="-1.2217304763960306 0.5235987755982988" />
              <geom class="visual" mesh="little_distal" material="skin" />
              <geom class="collision" size="0.0054693" fromto="0.0 0.0 0.0 0.0121307 0.0 0.0" />
              <site name="little_p4" />
              <site name="little_p5" pos="0.0176 0.0 0.0" />
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position class="human_default" name="thumb_abd" joint="thumb_abd" ctrlrange="-0.5235987755982988 0.5235987755982988" kp="2.52696" kv="0.0758088" />
    <position class="human_default" name="thumb_mcp" joint="thumb_mcp" ctrlrange="-1.5707963267948966 0.3490658503988659" kp="2.52691" kv="0.0758074" />
    <position class="human_default" name="thumb_pip" joint="thumb_pip" ctrlrange="-1.7453292519943295 0.0" kp="2.02265" kv="0.0606794" />
    <position class="human_default" name="thumb_dip" joint="thumb_dip" ctrlrange="-1.2217304763960306 0.5235987755982988" kp="1.92679" kv="0.0578036" />
    <position class="human_default" name="index_abd" joint="index_abd" ctrlrange="-0.5235987755982988 0.5235987755982988" kp="2.3731" kv="0.0711929" />
    <position class="human_default" name="index_mcp" joint="index_mcp" ctrlrange="-1.5707963267948966 0.3490658503988659" kp="2.37304" kv="0.0711912" />
    <position class="human_default" name="index_pip" joint="index_pip" ctrlrange="-1.7453292519943295 0.0" kp="1.95881" kv="0.0587644" />
    <position class="human_default" name="index_dip" joint="index_dip" ctrlrange="-1.2217304763960306 0.5235987755982988" kp="1.92171" kv="0.0576512" />
    <position class="human_default" name="middle_abd" joint="middle_abd" ctrlrange="-0.5235987755982988 0.5235987755982988" kp="2.56235" kv="0.0768706" />
    <position class="human_default" name="middle_mcp" joint="middle_mcp" ctrlrange="-1.5707963267948966 0.3490658503988659" kp="2.56228" kv="0.0768685" />
    <position class="human_default" name="middle_pip" joint="middle_pip" ctrlrange="-1.7453292519943295 0.0" kp="1.98592" kv="0.0595775" />
    <position class="human_default" name="middle_dip" joint="middle_dip" ctrlrange="-1.2217304763960306 0.5235987755982988" kp="1.92257" kv="0.0576772" />
    <position class="human_default" name="ring_abd" joint="ring_abd" ctrlrange="-0.5235987755982988 0.5235987755982988" kp="2.4052" kv="0.0721559" />
    <position class="human_default" name="ring_mcp" joint="ring_mcp" ctrlrange="-1.5707963267948966 0.3490658503988659" kp="2.40515" kv="0.0721544" />
    <position class="human_default" name="ring_pip" joint="ring_pip" ctrlrange="-1.7453292519943295 0.0" kp="1.97351" kv="0.0592054" />
    <position class="human_default" name="ring_dip" joint="ring_dip" ctrlrange="-1.2217304763960306 0.5235987755982988" kp="1.92218" kv="0.0576654" />
    <position class="human_default" name="little_abd" joint="little_abd" ctrlrange="-0.5235987755982988 0.5235987755982988" kp="2.06533" kv="0.06196" />
    <position class="human_default" name="little_mcp" joint="little_mcp" ctrlrange="-1.5707963267948966 0.3490658503988659" kp="2.06532" kv="0.0619595" />
    <position class="human_default" name="little_pip" joint="little_pip" ctrlrange="-1.7453292519943295 0.0" kp="1.93493" kv="0.058048" />
    <position class="human_default" name="little_dip" joint="little_dip" ctrlrange="-1.2217304763960306 0.5235987755982988" kp="1.92091" kv="0.0576273" />
  </actuator>
</mujoco>
