<!-- A five-bar linkage written by hand (not by mjcf.build.builder): two cranks on ground
     pivots 0.3 m apart, each driven by its own position servo, joined through two
     couplers; mobility two. Body frames sit off the joints (each joint has its own pos),
     the couplers' frames are turned, and the loop is cut at the couplers' common pin by a
     body/anchor-form connect (closed at qpos0 by definition). Positions to 3-4 digits. -->
<mujoco model="five-bar-hand">
  <compiler angle="degree"/>
  <option timestep="0.001" integrator="Euler" solver="Newton" tolerance="1e-10"/>

  <default>
    <joint type="hinge" axis="0 1 0" damping="0.02" armature="0.001"/>
    <geom type="capsule" size="0.008" density="2700" rgba="0.3 0.5 0.8 1"/>
    <position kp="40" kv="2" ctrlrange="-0.4 0.4"/>
  </default>

  <worldbody>
    <light pos="0 -2 2" dir="0 1 -1"/>
    <body name="frame" pos="0.1 0 0.5">
      <geom name="frame_bar" fromto="-0.02 0 0  0.32 0 0" size="0.01" rgba="0.4 0.4 0.4 1"/>
      <!-- left crank: frame 2 cm right of and 1 cm above its pivot at the frame's origin -->
      <body name="left_crank" pos="0.02 0 0.01">
        <joint name="left_motor" pos="-0.02 0 -0.01"/>
        <geom name="left_crank_bar" fromto="-0.02 0 -0.01  -0.061 0 0.1028"/>
        <!-- left coupler: its pin B at (-0.041, 0.1128) in the frame, frame turned 30 deg -->
        <body name="left_coupler" pos="-0.061 0 0.1028" euler="0 -30 0">
          <joint name="left_elbow"/>
          <geom name="left_coupler_bar" fromto="0 0 0  0.1376 0 0.2036"/>
        </body>
      </body>
      <!-- right crank: frame at its pivot E = (0.3, 0) of the frame, pin at its tip -->
      <body name="right_crank" pos="0.3 0 0">
        <joint name="right_motor"/>
        <geom name="right_crank_bar" fromto="0 0 0  0.041 0 0.1128"/>
        <body name="right_coupler" pos="0.05 0 0.12">
          <joint name="right_elbow" pos="-0.009 0 -0.0072"/>
          <geom name="right_coupler_bar" fromto="-0.009 0 -0.0072  -0.2 0 0.2"/>
        </body>
      </body>
    </body>
  </worldbody>

  <equality>
    <!-- the couplers' common pin C, cut open in the tree and closed here -->
    <connect name="pin_c" body1="right_coupler" body2="left_coupler" anchor="-0.2 0 0.2"
             solref="0.002 1" solimp="0.9999 0.9999 0.001 0.5 2"/>
  </equality>

  <actuator>
    <position name="left_servo" joint="left_motor"/>
    <position name="right_servo" joint="right_motor"/>
  </actuator>
</mujoco>
