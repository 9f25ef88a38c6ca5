<!--
  Obstacle-walking scene for mjx_biped: floor, the JVRC-1 robot, the paper
  layout's 4 obstacles and the destination marker.

  Obstacles and the destination are mocap bodies, so each vmapped env moves
  them through `mocap_pos` without touching the model. The obstacle geoms are
  vertical capsules: capsule-capsule against the legs is one of MJX's cheap
  analytic pairs. `mjx_biped.robot_model` adds or removes obstacle slots when
  a config asks for another count, and applies the solver settings of the
  config (the values below are the defaults of configs/paper.yaml).
-->
<mujoco model="jvrc1_obstacles">
  <include file="jvrc1.xml"/>

  <!-- 5 ms physics steps (5 per 25 ms control step), Newton with few
       iterations: stable for this model and ~5x cheaper than the reference's
       1 ms (see benchmarks/RESULTS.md) -->
  <option timestep="0.005" iterations="4" ls_iterations="8" solver="Newton"
          cone="pyramidal" integrator="implicitfast">
    <flag eulerdamp="disable"/>
  </option>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="160" elevation="-25" offwidth="1280" offheight="720"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.2 0.3 0.4" rgb2="0.15 0.2 0.3"
             width="512" height="512" mark="edge" markrgb="0.3 0.4 0.5"/>
    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0.1"/>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.4 0.6 0.8" rgb2="0 0 0" width="256" height="256"/>
  </asset>

  <worldbody>
    <light pos="0 0 5" dir="0 0 -1" directional="true" diffuse="0.6 0.6 0.6"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="grid" contype="1" conaffinity="0"
          condim="3" friction="1 0.005 0.0001"/>

    <body name="obstacle_0" mocap="true" pos="1.5 0.0 0">
      <geom name="obstacle_0" type="capsule" fromto="0 0 0.1 0 0 0.5" size="0.1"
            contype="8" conaffinity="0" condim="1" rgba="0.85 0.1 0.1 1"/>
    </body>
    <body name="obstacle_1" mocap="true" pos="1.0 -0.7 0">
      <geom name="obstacle_1" type="capsule" fromto="0 0 0.1 0 0 0.5" size="0.1"
            contype="8" conaffinity="0" condim="1" rgba="0.85 0.1 0.1 1"/>
    </body>
    <body name="obstacle_2" mocap="true" pos="2.3 0.5 0">
      <geom name="obstacle_2" type="capsule" fromto="0 0 0.1 0 0 0.5" size="0.1"
            contype="8" conaffinity="0" condim="1" rgba="0.85 0.1 0.1 1"/>
    </body>
    <body name="obstacle_3" mocap="true" pos="2.3 -0.6 0">
      <geom name="obstacle_3" type="capsule" fromto="0 0 0.1 0 0 0.5" size="0.1"
            contype="8" conaffinity="0" condim="1" rgba="0.85 0.1 0.1 1"/>
    </body>

    <body name="destination" mocap="true" pos="3.0 0 0">
      <geom name="destination" type="cylinder" size="0.3 0.003" contype="0" conaffinity="0"
            rgba="1 0 0 0.6"/>
      <geom name="destination_pole" type="cylinder" fromto="0 0 0 0 0 1.2" size="0.015"
            contype="0" conaffinity="0" rgba="1 0 0 1"/>
    </body>
  </worldbody>
</mujoco>
