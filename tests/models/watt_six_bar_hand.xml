<!-- A Watt six-bar (Watt II: two four-bars in series sharing the ternary rocker) written by
     hand, not by mjcf.build.builder. A crank on the ground pivot O2 (its servo the one
     input) drives the rocker on O4 through the coupler; a point C of the rocker drives the
     output link on O6 through a second coupler. The tree is cut at the first coupler's
     rocker pin B and at the second coupler's output pin D (body/anchor-form connects,
     closed at qpos0 by definition). Body frames sit off the joints, some turned; the
     mechanism stands 0.5 m above the world origin in the x-z plane. -->
<mujoco model="watt-six-bar-hand">
  <compiler angle="degree"/>
  <option timestep="0.001" integrator="Euler" solver="Newton" tolerance="1e-10"/>

  <default>
    <joint type="hinge" axis="0 1 0" damping="0.01" armature="0.001"/>
    <geom type="capsule" size="0.008" density="2700" rgba="0.8 0.5 0.2 1"/>
  </default>

  <worldbody>
    <light pos="0 -2 2" dir="0 1 -1"/>
    <body name="frame" pos="0 0 0.5">
      <geom name="frame_bar" fromto="0 0 0  0.8 0 0.05" size="0.01" rgba="0.4 0.4 0.4 1"/>
      <body name="crank" pos="0.03 0 0.02">
        <joint name="o2" pos="-0.03 0 -0.02"/>
        <geom name="crank_bar" fromto="-0.03 0 -0.02  0.03 0 0.0839"/>
        <body name="coupler" pos="0.03 0 0.0839" euler="0 20 0">
          <joint name="a"/>
          <geom name="coupler_bar" fromto="0 0 0  0.3165 0 0.2707"/>
        </body>
      </body>
      <!-- the ternary rocker: pivot O4 = (0.4, 0), pins B = (0.45, 0.25), C = (0.55, 0.1) -->
      <body name="rocker" pos="0.45 0 0.1" euler="0 -15 0">
        <joint name="o4" pos="-0.0742 0 -0.0837"/>
        <geom name="rocker_b" fromto="-0.0742 0 -0.0837  0.0388 0 0.1449"/>
        <geom name="rocker_c" fromto="-0.0742 0 -0.0837  0.0966 0 -0.0259"/>
        <body name="link5" pos="0.0966 0 -0.0259">
          <joint name="c"/>
          <geom name="link5_bar" fromto="0 0 0  0.2449 0 0.1414"/>
        </body>
      </body>
      <body name="output" pos="0.8 0 0.05">
        <joint name="o6"/>
        <geom name="output_bar" fromto="0 0 0  -0.05 0 0.25"/>
      </body>
    </body>
  </worldbody>

  <equality>
    <connect name="pin_b" body1="coupler" body2="rocker" anchor="0.3165 0 0.2707"
             solref="0.002 1" solimp="0.9999 0.9999 0.001 0.5 2"/>
    <connect name="pin_d" body1="output" body2="link5" anchor="-0.05 0 0.25"
             solref="0.002 1" solimp="0.9999 0.9999 0.001 0.5 2"/>
  </equality>

  <actuator>
    <position name="crank_servo" joint="o2" kp="200" kv="4" ctrlrange="-0.5 0.5"/>
  </actuator>
</mujoco>
