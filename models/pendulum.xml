<!-- dadbench pendulum: a rigid pole on a damped hinge, uncontrolled.
     Pole: 1 m capsule, 1 kg point-like bob at the tip (a sphere) so that the dynamics are
     close to the textbook  theta'' = -(g/l) sin(theta) - c theta'.
     The hinge angle is 0 when the pole hangs straight down. -->
<mujoco model="pendulum">
  <compiler angle="radian"/>
  <option timestep="0.01" integrator="RK4" gravity="0 0 -9.81"/>
  <default>
    <joint damping="0.05"/>
    <geom contype="0" conaffinity="0" rgba="0.8 0.6 0.4 1"/>
  </default>
  <worldbody>
    <light pos="0 -2 3" dir="0 1 -1"/>
    <geom name="floor" type="plane" size="2 2 0.1" pos="0 0 -1.5" rgba="0.9 0.9 0.9 1"/>
    <body name="pole" pos="0 0 0">
      <joint name="hinge" type="hinge" axis="0 1 0"/>
      <geom name="rod" type="capsule" fromto="0 0 0 0 0 -1" size="0.02" mass="0.05"/>
      <geom name="bob" type="sphere" pos="0 0 -1" size="0.06" mass="1" rgba="0.3 0.5 0.8 1"/>
      <site name="tip" pos="0 0 -1"/>
    </body>
  </worldbody>
</mujoco>
