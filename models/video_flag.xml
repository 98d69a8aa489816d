<!-- flag-v0's scene: a 12 x 8 flex cloth (edge damping 0.01 calms its flutter) pinned along
     one edge to a pole; the task's
     [[drive]] sets option/wind every frame. No shadows, no multisampling: CPU rendering
     costs ~1 ms a frame instead of ~25 ms. -->
<mujoco model="video_flag">
  <option timestep="0.01" wind="6 0 0" density="1.2" viscosity="0.00002"/>
  <visual>
    <quality shadowsize="0" offsamples="4"/>
    <global offwidth="128" offheight="128"/>
    <headlight ambient="0.5 0.5 0.5" diffuse="0.5 0.5 0.5"/>
  </visual>
  <worldbody>
    <light pos="0 -2 3" dir="0 1 -1" directional="true"/>
    <geom type="plane" size="3 3 0.1" rgba="0.15 0.2 0.15 1" pos="0 0 -1.2"/>
    <geom type="cylinder" fromto="0 0 -1.2 0 0 0.5" size="0.02" rgba="0.6 0.6 0.6 1"/>
    <flexcomp name="flag" type="grid" count="12 8 1" spacing="0.08 0.08 0.08" pos="0.44 0 0.2"
              euler="90 0 0" radius="0.005" dim="2" mass="0.1" rgba="0.9 0.8 0.2 1">
      <edge equality="true" damping="0.01"/>
      <pin gridrange="0 0 0 7"/>
    </flexcomp>
    <camera name="front" pos="0.45 -1.6 0.15" xyaxes="1 0 0 0 0 1" fovy="45"/>
  </worldbody>
</mujoco>
