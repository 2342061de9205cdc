<!-- A hydraulic excavator written by hand, the way a model is written outside the suite
     (not by mjcf.build.builder): degrees and euler frames, hinge axes (0 1 0), positions to
     3-5 digits, a free base welded to the world, a cab on a vertical swing hinge turned
     by 30 degrees (so no chain lies in the world x-z plane), and three hydraulic
     cylinders (barrel on a hinge, rod on a slide) whose rod ends are pinned to the
     driven link by body/anchor-form connects. The bucket cylinder turns the guide link,
     which drives the bucket through the H-link (cylinder crank -> four-bar). -->
<mujoco model="excavator-hand">
  <compiler angle="degree" eulerseq="xyz"/>
  <option timestep="0.001" integrator="implicitfast" solver="Newton" tolerance="1e-10"/>

  <asset>
    <!-- inline mesh: no file needed -->
    <mesh name="cab_shell" vertex="-0.6 -0.7 0  0.9 -0.7 0  0.9 0.7 0  -0.6 0.7 0
                                   -0.6 -0.7 1.1  0.5 -0.7 1.1  0.5 0.7 1.1  -0.6 0.7 1.1"/>
    <mesh name="bucket_shell" vertex="0 -0.45 0  0.5 -0.45 -0.3  0.2 -0.45 -0.7  0 0.45 0
                                      0.5 0.45 -0.3  0.2 0.45 -0.7"/>
  </asset>

  <default>
    <joint damping="50" armature="1"/>
    <geom type="capsule" size="0.06" density="2500" rgba="0.9 0.7 0.1 1"/>
    <default class="pin">
      <joint type="hinge" axis="0 1 0"/>
    </default>
    <default class="rod">
      <joint type="slide" axis="1 0 0"/>
      <geom size="0.04" rgba="0.8 0.8 0.8 1"/>
    </default>
  </default>

  <worldbody>
    <light pos="0 -6 8" dir="0 0.6 -0.8"/>
    <geom name="floor" type="plane" size="20 20 0.1" pos="0 0 -0.5" rgba="0.3 0.3 0.3 1"/>
    <body name="undercarriage" pos="0 0 0.4">
      <freejoint name="base_free"/>
      <geom name="tracks" type="box" size="1.6 1.2 0.3" mass="8000"/>
      <body name="cab" pos="0 0 0.3" euler="0 0 30">
        <joint name="swing" type="hinge" axis="0 0 1"/>
        <geom name="cab_shell" type="mesh" mesh="cab_shell" mass="6000"/>
        <body name="boom" pos="0.2 0 0.5" euler="0 -40 0">
          <joint name="boom_pin" class="pin"/>
          <geom name="boom_beam" fromto="0 0 0  5 0 0" size="0.15" mass="1500"/>
          <body name="arm" pos="5 0 0" euler="0 100 0">
            <joint name="arm_pin" class="pin"/>
            <geom name="arm_beam" fromto="-0.45 0 0.12  2.9 0 0" size="0.1" mass="700"/>
            <body name="guide_link" pos="2.42 0 0.04" euler="0 -120 0">
              <joint name="guide_pin" class="pin"/>
              <geom name="guide_bar" fromto="0 0 0  0.6 0 0" size="0.04" mass="40"/>
              <body name="h_link" pos="0.6 0 0" euler="0 132.5 0">
                <joint name="h_pin" class="pin"/>
                <geom name="h_bar" fromto="0 0 0  0.62 0 0" size="0.04" mass="40"/>
              </body>
            </body>
            <body name="bucket" pos="2.9 0 0">
              <joint name="bucket_pin" class="pin"/>
              <geom name="bucket_shell" type="mesh" mesh="bucket_shell" mass="500"/>
            </body>
            <body name="bucket_barrel" pos="0.35 0 0.3" euler="0 -8.3 0">
              <joint name="bucket_barrel_pin" class="pin"/>
              <geom name="bucket_barrel_tube" fromto="0 0 0  1.1 0 0" size="0.07" mass="60"/>
              <body name="bucket_rod" pos="1.79 0 0">
                <joint name="bucket_stroke" class="rod" range="-0.1 0.25"/>
                <geom name="bucket_rod_bar" class="rod" fromto="-1 0 0  0 0 0" mass="30"/>
              </body>
            </body>
          </body>
          <body name="arm_barrel" pos="2.5 0 0.35" euler="0 -1.5 0">
            <joint name="arm_barrel_pin" class="pin"/>
            <geom name="arm_barrel_tube" fromto="0 0 0  1.6 0 0" size="0.09" mass="150"/>
            <body name="arm_rod" pos="2.7 0 0">
              <!-- axis reversed: positive stroke retracts this rod -->
              <joint name="arm_stroke" class="rod" axis="-1 0 0" range="-0.2 0.35"/>
              <geom name="arm_rod_bar" class="rod" fromto="-1.4 0 0  0 0 0" mass="60"/>
            </body>
          </body>
        </body>
        <body name="boom_barrel" pos="0.6 0 0.1" euler="0 -47.7 0">
          <joint name="boom_barrel_pin" class="pin"/>
          <geom name="boom_barrel_tube" fromto="0 0 0  1.2 0 0" size="0.1" mass="200"/>
          <body name="boom_rod" pos="1.97 0 0.05">
            <joint name="boom_stroke" class="rod" range="-0.25 0.4"/>
            <geom name="boom_rod_bar" class="rod" fromto="-1.1 0 0  0 0 0" mass="80"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <contact>
    <!-- the links overlap at their pins and along the cylinders: no contact among them -->
    <exclude body1="cab" body2="boom_barrel"/>
    <exclude body1="boom" body2="boom_barrel"/>
    <exclude body1="boom" body2="boom_rod"/>
    <exclude body1="boom" body2="arm_rod"/>
    <exclude body1="arm" body2="arm_barrel"/>
    <exclude body1="arm" body2="arm_rod"/>
    <exclude body1="arm" body2="bucket_rod"/>
    <exclude body1="guide_link" body2="bucket_rod"/>
    <exclude body1="guide_link" body2="bucket_barrel"/>
    <exclude body1="h_link" body2="bucket"/>
    <exclude body1="arm" body2="h_link"/>
  </contact>

  <equality>
    <weld body1="undercarriage"/>
    <connect name="boom_rod_end" body1="boom" body2="boom_rod" anchor="2 0 -0.3"
             solref="0.002 1" solimp="0.9999 0.9999 0.001"/>
    <connect name="arm_rod_end" body1="arm" body2="arm_rod" anchor="-0.45 0 0.12"
             solref="0.002 1" solimp="0.9999 0.9999 0.001"/>
    <connect name="bucket_rod_end" body1="guide_link" body2="bucket_rod" anchor="0.6 0 0"
             solref="0.002 1" solimp="0.9999 0.9999 0.001"/>
    <connect name="h_link_end" body1="h_link" body2="bucket" anchor="0.62 0 0"
             solref="0.002 1" solimp="0.9999 0.9999 0.001"/>
  </equality>

  <actuator>
    <motor name="swing_motor" joint="swing" gear="100" ctrlrange="-1 1"/>
    <velocity name="boom_cylinder" joint="boom_stroke" kv="200000" ctrlrange="-0.3 0.3"/>
    <velocity name="arm_cylinder" joint="arm_stroke" kv="100000" ctrlrange="-0.3 0.3"/>
    <velocity name="bucket_cylinder" joint="bucket_stroke" kv="50000" ctrlrange="-0.3 0.3"/>
  </actuator>
</mujoco>
