<!-- pumpjack-v0's scene: a crank-rocker linkage (crank, pitman arm, walking beam with a
     horse head), closed by an equality constraint. The crank carries a large counterweight,
     as real pumpjacks do, so that one 32 x 32 frame shows the crank's phase (up- or
     down-stroke), not only the beam's angle. The crank's velocity servo follows the
     task's [[drive]]: a motor speed that drifts slowly. -->
<mujoco model="video_pumpjack">
  <option timestep="0.005" gravity="0 0 -9.81" integrator="implicitfast"/>
  <visual>
    <quality shadowsize="0" offsamples="4"/>
    <global offwidth="128" offheight="128"/>
    <headlight ambient="0.5 0.5 0.5" diffuse="0.5 0.5 0.5"/>
  </visual>
  <default><geom contype="0" conaffinity="0" density="300"/></default>
  <worldbody>
    <light pos="0 -3 3" dir="0 1 -1" directional="true"/>
    <geom type="plane" size="5 5 0.1" rgba="0.45 0.4 0.3 1" pos="0 0 -0.1"/>
    <geom type="box" pos="0 0.12 0.45" size="0.05 0.02 0.55" rgba="0.5 0.5 0.55 1"/>
    <geom type="box" pos="-0.5 0.12 0.15" size="0.06 0.02 0.25" rgba="0.5 0.5 0.55 1"/>
    <body name="beam" pos="0 0 1.0">
      <joint name="beam" type="hinge" axis="0 1 0" damping="0.5"/>
      <geom type="box" size="0.75 0.03 0.07" rgba="0.2 0.2 0.25 1"/>
      <geom type="box" pos="0.78 0 -0.12" size="0.06 0.03 0.18" rgba="0.85 0.75 0.1 1"/>
    </body>
    <body name="crank" pos="-0.47 0 0.4">
      <joint name="crank" type="hinge" axis="0 1 0" damping="0.2"/>
      <geom type="box" pos="0.0 0 0" size="0.14 0.03 0.05" rgba="0.7 0.15 0.1 1"/>
      <geom type="box" pos="-0.22 0 0" size="0.12 0.03 0.16" rgba="0.95 0.35 0.2 1"/>
      <body name="pitman" pos="0.12 -0.05 0">
        <joint name="pitman" type="hinge" axis="0 1 0"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.6" size="0.04" rgba="0.6 0.6 0.6 1"/>
      </body>
    </body>
    <camera name="front" pos="0 -3.0 0.7" xyaxes="1 0 0 0 0 1" fovy="45"/>
  </worldbody>
  <equality>
    <connect body1="pitman" body2="beam" anchor="0 0 0.6"/>
  </equality>
  <actuator>
    <velocity name="crank" joint="crank" kv="5"/>
  </actuator>
</mujoco>
