<!-- windfarm-v0's scene: three turbines under one drifting wind. Each rotor is a hinge
     with damping; the task's [[drive]] sets one wind speed as the torque of all three
     motors, so each rotor spins at torque / damping after its own lag (rotor inertia /
     damping): the speeds drift together but not in step. The blades are 0.14 m wide so
     that 32 x 32 frames resolve them. -->
<mujoco model="video_windfarm">
  <option timestep="0.01" gravity="0 0 0"/>
  <visual>
    <quality shadowsize="0" offsamples="4"/>
    <global offwidth="128" offheight="128"/>
    <headlight ambient="0.5 0.5 0.5" diffuse="0.5 0.5 0.5"/>
  </visual>
  <default>
    <geom contype="0" conaffinity="0"/>
    <default class="blade"><geom type="box" size="0.07 0.01 0.35" rgba="0.95 0.95 0.95 1" mass="0.5"/></default>
  </default>
  <worldbody>
    <light pos="0 -3 3" dir="0 1 -1" directional="true"/>
    <geom type="plane" size="5 5 0.1" rgba="0.2 0.35 0.2 1" pos="0 0 -1.2"/>
    <geom type="cylinder" fromto="-0.9 0.1 -1.2 -0.9 0.1 0.2" size="0.025" rgba="0.7 0.7 0.7 1"/>
    <geom type="cylinder" fromto="0 0.1 -1.2 0 0.1 0.35" size="0.025" rgba="0.7 0.7 0.7 1"/>
    <geom type="cylinder" fromto="0.9 0.1 -1.2 0.9 0.1 0.1" size="0.025" rgba="0.7 0.7 0.7 1"/>
    <body name="rotor1" pos="-0.9 0 0.2">
      <joint name="rotor1" type="hinge" axis="0 1 0" damping="1.0"/>
      <geom type="sphere" size="0.05" rgba="0.8 0.8 0.8 1" mass="0.2"/>
      <geom class="blade" pos="0 0 0.35" euler="0 0 0"/>
      <geom class="blade" pos="0.303 0 -0.175" euler="0 120 0"/>
      <geom class="blade" pos="-0.303 0 -0.175" euler="0 240 0"/>
    </body>
    <body name="rotor2" pos="0 0 0.35">
      <joint name="rotor2" type="hinge" axis="0 1 0" damping="1.1"/>
      <geom type="sphere" size="0.05" rgba="0.8 0.8 0.8 1" mass="0.2"/>
      <geom class="blade" pos="0 0 0.35" euler="0 0 0"/>
      <geom class="blade" pos="0.303 0 -0.175" euler="0 120 0"/>
      <geom class="blade" pos="-0.303 0 -0.175" euler="0 240 0"/>
    </body>
    <body name="rotor3" pos="0.9 0 0.1">
      <joint name="rotor3" type="hinge" axis="0 1 0" damping="0.9"/>
      <geom type="sphere" size="0.05" rgba="0.8 0.8 0.8 1" mass="0.2"/>
      <geom class="blade" pos="0 0 0.35" euler="0 0 0"/>
      <geom class="blade" pos="0.303 0 -0.175" euler="0 120 0"/>
      <geom class="blade" pos="-0.303 0 -0.175" euler="0 240 0"/>
    </body>
    <camera name="front" pos="0 -3.2 0.1" xyaxes="1 0 0 0 0 1" fovy="45"/>
  </worldbody>
  <actuator>
    <motor name="rotor1" joint="rotor1" gear="1"/>
    <motor name="rotor2" joint="rotor2" gear="1"/>
    <motor name="rotor3" joint="rotor3" gear="1"/>
  </actuator>
</mujoco>
