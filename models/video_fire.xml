<!-- fire-v0's scene: five flame-coloured cloth ribbons pinned along their bottom edge and
     held up by an updraft; the task's [[drive]] makes the draft turbulent (short
     correlation time, gusts in every direction), so the ribbons flicker irregularly, an
     analogue of the paper's fireplace. -->
<mujoco model="video_fire">
  <option timestep="0.01" wind="0 0 6" density="1.2" viscosity="0.00002" gravity="0 0 -1"/>
  <visual>
    <quality shadowsize="0" offsamples="4"/>
    <global offwidth="128" offheight="128"/>
    <headlight ambient="0.6 0.6 0.6" diffuse="0.4 0.4 0.4"/>
  </visual>
  <worldbody>
    <light pos="0 -2 3" dir="0 1 -1" directional="true"/>
    <geom type="box" pos="0 0 -0.62" size="0.6 0.1 0.05" rgba="0.25 0.15 0.1 1" contype="0" conaffinity="0"/>
    <flexcomp name="r1" type="grid" count="2 7 1" spacing="0.06 0.08 0.08" pos="-0.4 0 -0.3" euler="90 0 0" radius="0.004" dim="2" mass="0.02" rgba="1 0.45 0.05 1">
      <edge equality="true" damping="0.001"/><pin gridrange="0 0 1 0"/>
    </flexcomp>
    <flexcomp name="r2" type="grid" count="2 8 1" spacing="0.06 0.08 0.08" pos="-0.2 0 -0.26" euler="90 0 0" radius="0.004" dim="2" mass="0.02" rgba="1 0.7 0.1 1">
      <edge equality="true" damping="0.001"/><pin gridrange="0 0 1 0"/>
    </flexcomp>
    <flexcomp name="r3" type="grid" count="2 9 1" spacing="0.06 0.08 0.08" pos="0 0 -0.22" euler="90 0 0" radius="0.004" dim="2" mass="0.02" rgba="1 0.9 0.3 1">
      <edge equality="true" damping="0.001"/><pin gridrange="0 0 1 0"/>
    </flexcomp>
    <flexcomp name="r4" type="grid" count="2 8 1" spacing="0.06 0.08 0.08" pos="0.2 0 -0.26" euler="90 0 0" radius="0.004" dim="2" mass="0.02" rgba="1 0.6 0.05 1">
      <edge equality="true" damping="0.001"/><pin gridrange="0 0 1 0"/>
    </flexcomp>
    <flexcomp name="r5" type="grid" count="2 7 1" spacing="0.06 0.08 0.08" pos="0.4 0 -0.3" euler="90 0 0" radius="0.004" dim="2" mass="0.02" rgba="1 0.35 0.05 1">
      <edge equality="true" damping="0.001"/><pin gridrange="0 0 1 0"/>
    </flexcomp>
    <camera name="front" pos="0 -2.0 -0.05" xyaxes="1 0 0 0 0 1" fovy="45"/>
  </worldbody>
</mujoco>
