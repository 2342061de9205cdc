<!-- A Stephenson six-bar (Stephenson III: a four-bar whose ternary coupler drives an output
     link through a dyad; the two ternary links, ground and coupler, are not joined to each
     other) written by hand, not by mjcf.build.builder. The crank on O2 (its servo the one
     input) turns the coupler (pins A, B, P), held by the rocker on O4; the coupler point P
     drives the output link on O6 through link5. The tree hangs the rocker from the coupler
     and is cut at the rocker's ground pivot O4 and at link5's output pin Q (body/anchor-form
     connects, closed at qpos0 by definition). Body frames sit off the joints, some turned;
     the mechanism stands 0.5 m above the world origin in the x-z plane. -->
<mujoco model="stephenson-six-bar-hand">
  <compiler angle="degree"/>
  <option timestep="0.001" integrator="Euler" solver="Newton" tolerance="1e-10"/>

  <default>
    <joint type="hinge" axis="0 1 0" damping="0.01" armature="0.001"/>
    <geom type="capsule" size="0.008" density="2700" rgba="0.3 0.7 0.4 1"/>
  </default>

  <worldbody>
    <light pos="0 -2 2" dir="0 1 -1"/>
    <body name="frame" pos="0 0 0.5">
      <geom name="frame_bar" fromto="0 0 0  0.75 0 0.15" size="0.01" rgba="0.4 0.4 0.4 1"/>
      <!-- the crank's frame at its pin A = (0.041, 0.1128), its pivot O2 at the origin -->
      <body name="crank" pos="0.041 0 0.1128">
        <joint name="o2" pos="-0.041 0 -0.1128"/>
        <geom name="crank_bar" fromto="-0.041 0 -0.1128  0 0 0"/>
        <!-- the ternary coupler: pins A, B = (0.45, 0.25), P = (0.3, 0.4), frame turned -->
        <body name="coupler" euler="0 -10 0">
          <joint name="a"/>
          <geom name="coupler_ab" fromto="0 0 0  0.4266 0 0.0641"/>
          <geom name="coupler_ap" fromto="0 0 0  0.3049 0 0.2379"/>
          <body name="rocker" pos="0.4266 0 0.0641" euler="0 25 0">
            <joint name="b"/>
            <geom name="rocker_bar" fromto="0 0 0  0.0164 0 -0.2544"/>
          </body>
          <body name="link5" pos="0.3049 0 0.2379">
            <joint name="p"/>
            <geom name="link5_bar" fromto="0 0 0  0.3128 0 0.0463"/>
          </body>
        </body>
      </body>
      <body name="output" pos="0.75 0 0.15">
        <joint name="o6"/>
        <geom name="output_bar" fromto="0 0 0  -0.15 0 0.35"/>
      </body>
    </body>
  </worldbody>

  <equality>
    <connect name="pivot_o4" body1="rocker" body2="frame" anchor="0.0164 0 -0.2544"
             solref="0.002 1" solimp="0.9999 0.9999 0.001 0.5 2"/>
    <connect name="pin_q" body1="link5" body2="output" anchor="0.3128 0 0.0463"
             solref="0.002 1" solimp="0.9999 0.9999 0.001 0.5 2"/>
  </equality>

  <actuator>
    <position name="crank_servo" joint="o2" kp="200" kv="4" ctrlrange="-0.5 0.5"/>
  </actuator>
</mujoco>
