<!-- chain-v0's scene: a hanging chain of 10 capsule links on damped ball joints (it follows
     the wind rather than swinging freely), blown by a
     gusty wind (MuJoCo's inertia-box fluid model: density and viscosity of air). The
     task's [[drive]] sets option/wind every frame. -->
<mujoco model="video_chain">
  <option timestep="0.01" density="1.2" viscosity="0.00002" wind="0 0 0" integrator="implicitfast"/>
  <visual>
    <quality shadowsize="0" offsamples="4"/>
    <global offwidth="128" offheight="128"/>
    <headlight ambient="0.5 0.5 0.5" diffuse="0.5 0.5 0.5"/>
  </visual>
  <default><geom contype="0" conaffinity="0" density="40"/></default>
  <worldbody>
    <light pos="0 -3 3" dir="0 1 -1" directional="true"/>
    <geom type="box" pos="0 0 0.62" size="0.4 0.04 0.02" rgba="0.5 0.5 0.5 1"/>
    <body name="anchor" pos="0 0 0.6">
    <body name="l0" pos="0 0 0">
      <joint name="j0" type="ball" damping="0.3"/>
      <geom type="capsule" fromto="0 0 0 0 0 -0.12" size="0.04" rgba="0.85 0.5 0.2 1"/>
      <body name="l1" pos="0 0 -0.12">
        <joint name="j1" type="ball" damping="0.3"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.12" size="0.04" rgba="0.85 0.5 0.2 1"/>
        <body name="l2" pos="0 0 -0.12">
          <joint name="j2" type="ball" damping="0.3"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.12" size="0.04" rgba="0.85 0.5 0.2 1"/>
          <body name="l3" pos="0 0 -0.12">
            <joint name="j3" type="ball" damping="0.3"/>
            <geom type="capsule" fromto="0 0 0 0 0 -0.12" size="0.04" rgba="0.85 0.5 0.2 1"/>
            <body name="l4" pos="0 0 -0.12">
              <joint name="j4" type="ball" damping="0.3"/>
              <geom type="capsule" fromto="0 0 0 0 0 -0.12" size="0.04" rgba="0.85 0.5 0.2 1"/>
              <body name="l5" pos="0 0 -0.12">
                <joint name="j5" type="ball" damping="0.3"/>
                <geom type="capsule" fromto="0 0 0 0 0 -0.12" size="0.04" rgba="0.85 0.5 0.2 1"/>
                <body name="l6" pos="0 0 -0.12">
                  <joint name="j6" type="ball" damping="0.3"/>
                  <geom type="capsule" fromto="0 0 0 0 0 -0.12" size="0.04" rgba="0.85 0.5 0.2 1"/>
                  <body name="l7" pos="0 0 -0.12">
                    <joint name="j7" type="ball" damping="0.3"/>
                    <geom type="capsule" fromto="0 0 0 0 0 -0.12" size="0.04" rgba="0.85 0.5 0.2 1"/>
                    <body name="l8" pos="0 0 -0.12">
                      <joint name="j8" type="ball" damping="0.3"/>
                      <geom type="capsule" fromto="0 0 0 0 0 -0.12" size="0.04" rgba="0.85 0.5 0.2 1"/>
                      <body name="l9" pos="0 0 -0.12">
                        <joint name="j9" type="ball" damping="0.3"/>
                        <geom type="capsule" fromto="0 0 0 0 0 -0.12" size="0.04" rgba="0.85 0.5 0.2 1"/>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
    </body>
    <camera name="front" pos="0 -1.5 0.0" xyaxes="1 0 0 0 0 1" fovy="45"/>
  </worldbody>
</mujoco>
