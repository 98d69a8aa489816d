<!-- dadbench cartpole: a cart on a damped rail with a pole on a damped hinge, uncontrolled.
     Dimensions follow the classic cart-pole (Barto, Sutton & Anderson 1983): cart 1 kg,
     pole 0.1 kg with half-length 0.5 m. The hinge angle is 0 with the pole upright. -->
<mujoco model="cartpole">
  <compiler angle="radian"/>
  <option timestep="0.01" integrator="RK4" gravity="0 0 -9.81"/>
  <default>
    <geom contype="0" conaffinity="0"/>
  </default>
  <worldbody>
    <light pos="0 -3 3" dir="0 1 -1"/>
    <geom name="floor" type="plane" size="6 2 0.1" pos="0 0 -0.1" rgba="0.9 0.9 0.9 1"/>
    <geom name="rail" type="capsule" fromto="-5 0 0 5 0 0" size="0.01" rgba="0.4 0.4 0.4 1"/>
    <body name="cart" pos="0 0 0">
      <joint name="slider" type="slide" axis="1 0 0" damping="0.5"/>
      <geom name="cart" type="box" size="0.2 0.1 0.05" mass="1" rgba="0.3 0.5 0.8 1"/>
      <body name="pole" pos="0 0 0">
        <joint name="hinge" type="hinge" axis="0 1 0" damping="0.02"/>
        <geom name="pole" type="capsule" fromto="0 0 0 0 0 1" size="0.02" mass="0.1"
              rgba="0.8 0.6 0.4 1"/>
        <site name="tip" pos="0 0 1"/>
      </body>
    </body>
  </worldbody>
</mujoco>
