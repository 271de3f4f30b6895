<mujoco model="sedan">
  <compiler angle="radian"/>
  <option timestep="0.002" integrator="implicitfast"/>
  <default>
    <default class="/">
      <default class="sedan_visual">
        <geom contype="0" conaffinity="0" group="1"/>
      </default>
    </default>
  </default>
  <asset>
    <material name="paint" class="/" rgba="0.55 0.08 0.08 1"/>
    <material name="rubber" class="/" rgba="0.08 0.08 0.08 1"/>
  </asset>
  <worldbody>
    <body name="chassis" pos="0 0 0">
      <freejoint name="root"/>
      <inertial pos="0.035425101 0 0.57391903" mass="1482" diaginertia="600 2800 2531.8998"/>
      <geom name="body_shell" class="sedan_visual" type="box" size="2.3725 0.8875 0.32" material="paint" mass="0" pos="-0.2125 0 0.619"/>
      <site name="imu" class="/" pos="0.035425101 0 0.57391903" size="0.03"/>
      <body name="upright_fl" pos="1.11 0.8075 0.339">
        <joint name="susp_fl" class="/" type="slide" axis="0 0.12290019 0.99241904" limited="true" solreflimit="0.012454905 1" stiffness="29546.866" range="-0.08 0.08" springref="-0.15188603" armature="0" damping="2560.7284"/>
        <inertial pos="0 0 0" mass="18" diaginertia="0.4 0.4 0.4"/>
        <body name="knuckle_fl">
          <joint name="steer_fl" class="/" type="hinge" axis="0 0 1" limited="true" range="-0.8 0.8" damping="2"/>
          <inertial pos="0 0 0" mass="2" diaginertia="0.05 0.05 0.05"/>
          <site name="patch_fl" class="/" pos="0 0 -0.339" size="0.02"/>
          <body name="wheel_fl">
            <joint name="spin_fl" class="/" type="hinge" axis="0 1 0" solreffriction="0.004 1" solimpfriction="0.999 0.9999 0.001 0.5 2"/>
            <inertial pos="0 0 0" mass="22" diaginertia="0.72 1.2 0.72"/>
            <geom name="tire_fl" class="/" type="sphere" contype="1" conaffinity="0" condim="1" group="3" priority="2" size="0.339" mass="0" solref="0.006 1" rgba="0 0 0 0"/>
            <site name="touch_fl" class="/" group="4" size="0.439" rgba="0 0 0 0"/>
            <geom name="tire_visual_fl" class="sedan_visual" type="cylinder" size="0.339 0.11" material="rubber" mass="0" quat="0.70710678 0.70710678 0 0"/>
            <geom name="hub_fl" class="sedan_visual" type="box" size="0.18 0.115 0.04" mass="0" rgba="0.7 0.7 0.7 1"/>
          </body>
        </body>
      </body>
      <body name="upright_fr" pos="1.11 -0.8075 0.339">
        <joint name="susp_fr" class="/" type="slide" axis="0 -0.12290019 0.99241904" limited="true" solreflimit="0.012454905 1" stiffness="29546.866" range="-0.08 0.08" springref="-0.15188603" armature="0" damping="2560.7284"/>
        <inertial pos="0 0 0" mass="18" diaginertia="0.4 0.4 0.4"/>
        <body name="knuckle_fr">
          <joint name="steer_fr" class="/" type="hinge" axis="0 0 1" limited="true" range="-0.8 0.8" damping="2"/>
          <inertial pos="0 0 0" mass="2" diaginertia="0.05 0.05 0.05"/>
          <site name="patch_fr" class="/" pos="0 0 -0.339" size="0.02"/>
          <body name="wheel_fr">
            <joint name="spin_fr" class="/" type="hinge" axis="0 1 0" solreffriction="0.004 1" solimpfriction="0.999 0.9999 0.001 0.5 2"/>
            <inertial pos="0 0 0" mass="22" diaginertia="0.72 1.2 0.72"/>
            <geom name="tire_fr" class="/" type="sphere" contype="1" conaffinity="0" condim="1" group="3" priority="2" size="0.339" mass="0" solref="0.006 1" rgba="0 0 0 0"/>
            <site name="touch_fr" class="/" group="4" size="0.439" rgba="0 0 0 0"/>
            <geom name="tire_visual_fr" class="sedan_visual" type="cylinder" size="0.339 0.11" material="rubber" mass="0" quat="0.70710678 0.70710678 0 0"/>
            <geom name="hub_fr" class="sedan_visual" type="box" size="0.18 0.115 0.04" mass="0" rgba="0.7 0.7 0.7 1"/>
          </body>
        </body>
      </body>
      <body name="upright_rl" pos="-1.735 0.81 0.339">
        <joint name="susp_rl" class="/" type="slide" axis="0 0.12252657 0.99246523" limited="true" solreflimit="0.012454905 1" stiffness="27579.643" range="-0.08 0.08" springref="-0.098768844" armature="0" damping="2363.9694"/>
        <inertial pos="0 0 0" mass="20" diaginertia="0.4 0.4 0.4"/>
        <site name="patch_rl" class="/" pos="0 0 -0.339" size="0.02"/>
        <body name="wheel_rl">
          <joint name="spin_rl" class="/" type="hinge" axis="0 1 0" solreffriction="0.004 1" solimpfriction="0.999 0.9999 0.001 0.5 2"/>
          <inertial pos="0 0 0" mass="22" diaginertia="0.72 1.2 0.72"/>
          <geom name="tire_rl" class="/" type="sphere" contype="1" conaffinity="0" condim="1" group="3" priority="2" size="0.339" mass="0" solref="0.006 1" rgba="0 0 0 0"/>
          <site name="touch_rl" class="/" group="4" size="0.439" rgba="0 0 0 0"/>
          <geom name="tire_visual_rl" class="sedan_visual" type="cylinder" size="0.339 0.11" material="rubber" mass="0" quat="0.70710678 0.70710678 0 0"/>
          <geom name="hub_rl" class="sedan_visual" type="box" size="0.18 0.115 0.04" mass="0" rgba="0.7 0.7 0.7 1"/>
        </body>
      </body>
      <body name="upright_rr" pos="-1.735 -0.81 0.339">
        <joint name="susp_rr" class="/" type="slide" axis="0 -0.12252657 0.99246523" limited="true" solreflimit="0.012454905 1" stiffness="27579.643" range="-0.08 0.08" springref="-0.098768844" armature="0" damping="2363.9694"/>
        <inertial pos="0 0 0" mass="20" diaginertia="0.4 0.4 0.4"/>
        <site name="patch_rr" class="/" pos="0 0 -0.339" size="0.02"/>
        <body name="wheel_rr">
          <joint name="spin_rr" class="/" type="hinge" axis="0 1 0" solreffriction="0.004 1" solimpfriction="0.999 0.9999 0.001 0.5 2"/>
          <inertial pos="0 0 0" mass="22" diaginertia="0.72 1.2 0.72"/>
          <geom name="tire_rr" class="/" type="sphere" contype="1" conaffinity="0" condim="1" group="3" priority="2" size="0.339" mass="0" solref="0.006 1" rgba="0 0 0 0"/>
          <site name="touch_rr" class="/" group="4" size="0.439" rgba="0 0 0 0"/>
          <geom name="tire_visual_rr" class="sedan_visual" type="cylinder" size="0.339 0.11" material="rubber" mass="0" quat="0.70710678 0.70710678 0 0"/>
          <geom name="hub_rr" class="sedan_visual" type="box" size="0.18 0.115 0.04" mass="0" rgba="0.7 0.7 0.7 1"/>
        </body>
      </body>
    </body>
  </worldbody>
  <tendon>
    <fixed name="anti_roll_f" class="/" stiffness="5286.5599">
      <joint joint="susp_fl" coef="1"/>
      <joint joint="susp_fr" coef="-1"/>
    </fixed>
    <fixed name="anti_roll_r" class="/" stiffness="2251.9141">
      <joint joint="susp_rl" coef="1"/>
      <joint joint="susp_rr" coef="-1"/>
    </fixed>
  </tendon>
  <actuator>
    <position name="steer_fl" class="/" ctrlrange="-0.8 0.8" ctrllimited="true" joint="steer_fl" kp="4000" kv="120"/>
    <position name="steer_fr" class="/" ctrlrange="-0.8 0.8" ctrllimited="true" joint="steer_fr" kp="4000" kv="120"/>
  </actuator>
  <sensor>
    <velocimeter name="patch_vel_fl" site="patch_fl"/>
    <velocimeter name="patch_vel_fr" site="patch_fr"/>
    <velocimeter name="patch_vel_rl" site="patch_rl"/>
    <velocimeter name="patch_vel_rr" site="patch_rr"/>
    <touch name="load_fl" site="touch_fl"/>
    <touch name="load_fr" site="touch_fr"/>
    <touch name="load_rl" site="touch_rl"/>
    <touch name="load_rr" site="touch_rr"/>
  </sensor>
</mujoco>
