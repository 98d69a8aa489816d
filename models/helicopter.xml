<!-- dadbench helicopter: a rigid-body helicopter near hover (the paper's third test bench).

     Dynamics: the "very crude helicopter model, okay around hover" of the XCell Tempest
     identified by Abbeel, Ganapathi & Ng, "Learning vehicular dynamics, with application
     to modeling helicopters" (NIPS 2005), as published in the RL-Competition helicopter
     hover domain (rl-community.org "Helicopter (Java)", HelicopterTask.java constants
     heli_model_*; also rlpy's HelicopterHover). Per unit mass and inertia, body frame:

       u' = -0.18 u                    + gravity_x                    (u_drag = 0.18)
       v' = -0.43 v - 0.54             + gravity_y                    (v_drag, tail_rotor_side_thrust)
       w' = -0.49 w - 42.15 a_coll     + gravity_z                    (w_drag, u3_w)
       p' = -12.78 p + 33.04 a_roll                                   (p_drag, u0_p)
       q' = -10.12 q - 33.32 a_pitch                                  (q_drag, u1_q)
       r' = -8.16  r + 70.54 a_yaw                                    (r_drag, u2_r)

     Those equations are in the NED body frame (x forward, y right, z down). MuJoCo uses
     x forward, y LEFT, z UP, so y, z, q and r change sign here:
       v' = -0.43 v + 0.54,  w' = -0.49 w + 42.15 a_coll,
       q' = -10.12 q + 33.32 a_pitch,  r' = -8.16 r - 70.54 a_yaw.
     The commands a_* keep their original meaning and sign.

     Gravity 9.81 m/s^2. The original integrates at 100 Hz with Euler steps and controls at
     10 Hz: timestep 0.01 s, integrator Euler (semi-implicit); the task controls every
     0.1 s. Mass 1 kg and unit inertia make the coefficients accelerations ("per unit mass
     and inertia"); a spherical inertia has no gyroscopic term, as in the original.

     Rotor and servo lag (not in the original model, our choice): each command reaches its
     force through a first-order filter (dyntype="filter"): 0.05 s for the three servos
     (cyclic roll/pitch, tail pitch), 0.1 s for the collective (rotor thrust build-up).
     Commands are limited to [-1, 1] (ctrlrange); the hover collective is about 0.23.

     Drag, and the constant tail-rotor side thrust, are site actuators with no control
     input (gain 0) and an affine velocity bias: force = biasprm[0] + biasprm[2] * velocity,
     where a site actuator's velocity is the body-frame velocity along its gear axis. So all
     forces are in the MJCF; no Python forces are applied per step. No contacts. -->
<mujoco model="helicopter">
  <compiler angle="radian" inertiafromgeom="false"/>
  <option timestep="0.01" integrator="Euler" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>
  <default>
    <geom contype="0" conaffinity="0" mass="0"/>
    <general ctrllimited="true"/>
    <default class="drag">
      <general gaintype="fixed" gainprm="0" biastype="affine" ctrllimited="false"/>
    </default>
  </default>
  <worldbody>
    <light pos="0 -4 6" dir="0 0.5 -1"/>
    <geom name="ground" type="plane" size="10 10 0.1" pos="0 0 -5" rgba="0.85 0.85 0.85 1"/>
    <body name="heli" pos="0 0 0">
      <freejoint name="heli"/>
      <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
      <geom name="fuselage" type="ellipsoid" size="0.45 0.15 0.18" rgba="0.8 0.2 0.2 1"/>
      <geom name="boom" type="capsule" fromto="-0.3 0 0.05 -1.1 0 0.1" size="0.03"
            rgba="0.3 0.3 0.3 1"/>
      <geom name="tail_rotor" type="cylinder" pos="-1.1 0.04 0.1" zaxis="0 1 0"
            size="0.15 0.005" rgba="0.2 0.2 0.2 0.6"/>
      <geom name="mast" type="capsule" fromto="0 0 0.15 0 0 0.3" size="0.02"
            rgba="0.3 0.3 0.3 1"/>
      <geom name="rotor" type="cylinder" pos="0 0 0.3" size="0.9 0.005"
            rgba="0.2 0.2 0.2 0.4"/>
      <site name="cg" pos="0 0 0"/>
    </body>
  </worldbody>
  <actuator>
    <!-- commanded inputs (the LQR's controls), first so that ctrl[0:4] are the commands -->
    <general name="roll" site="cg" gear="0 0 0 1 0 0" ctrlrange="-1 1"
             dyntype="filter" dynprm="0.05" gainprm="33.04"/>
    <general name="pitch" site="cg" gear="0 0 0 0 1 0" ctrlrange="-1 1"
             dyntype="filter" dynprm="0.05" gainprm="33.32"/>
    <general name="yaw" site="cg" gear="0 0 0 0 0 1" ctrlrange="-1 1"
             dyntype="filter" dynprm="0.05" gainprm="-70.54"/>
    <general name="collective" site="cg" gear="0 0 1 0 0 0" ctrlrange="-1 1"
             dyntype="filter" dynprm="0.1" gainprm="42.15"/>
    <!-- passive body-frame drag (and the tail rotor's side thrust on v) -->
    <general name="drag_u" class="drag" site="cg" gear="1 0 0 0 0 0" biasprm="0 0 -0.18"/>
    <general name="drag_v" class="drag" site="cg" gear="0 1 0 0 0 0" biasprm="0.54 0 -0.43"/>
    <general name="drag_w" class="drag" site="cg" gear="0 0 1 0 0 0" biasprm="0 0 -0.49"/>
    <general name="drag_p" class="drag" site="cg" gear="0 0 0 1 0 0" biasprm="0 0 -12.78"/>
    <general name="drag_q" class="drag" site="cg" gear="0 0 0 0 1 0" biasprm="0 0 -10.12"/>
    <general name="drag_r" class="drag" site="cg" gear="0 0 0 0 0 1" biasprm="0 0 -8.16"/>
  </actuator>
</mujoco>
