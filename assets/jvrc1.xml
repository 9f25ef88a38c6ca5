<!--
  JVRC-1 humanoid, leg-only actuation, authored for mjx_biped.

  Figures (body offsets, masses, inertias, joint axes, ranges, armature,
  damping) follow the JVRC-1 description by AIST (BSD-2-Clause). Geometry is
  ours: primitives only, so that MJX uses its cheap analytic collision paths.

  Only the 12 leg joints exist. Waist, neck, arms and hands are welded at the
  half-sitting posture (shoulder pitch -0.052, shoulder roll -/+0.17, elbow
  pitch -0.524 rad); `fusestatic` merges those bodies into the pelvis while
  keeping their mass and inertia, so the full robot's 62.4 kg stay.

  Collision bits (contype / conaffinity):
    floor       1 / 0     feet boxes  0 / 1     (feet touch only the floor)
    left leg    2 / 4+8   right leg   4 / 2+8   (leg crossing = self-collision)
    obstacles   8 / 0     foot bumper 0 / 8     (obstacle contact)
-->
<mujoco model="jvrc1">
  <compiler angle="radian" fusestatic="true" autolimits="true"/>

  <default>
    <default class="leg">
      <joint damping="0.2" limited="true"/>
      <general biastype="affine" ctrllimited="false"/>
    </default>
    <default class="foot">
      <geom type="box" size="0.1 0.05 0.01" pos="0.029 0 -0.09778" contype="0" conaffinity="1"
            condim="3" friction="1 0.005 0.0001" rgba="0.25 0.25 0.3 1"/>
    </default>
    <default class="bumper">
      <geom type="capsule" size="0.035" fromto="-0.06 0 -0.075 0.12 0 -0.075" contype="0" conaffinity="8"
            condim="1" rgba="0.25 0.25 0.3 0.4" group="3"/>
    </default>
    <default class="left_link">
      <geom type="capsule" contype="2" conaffinity="12" condim="1" rgba="0.75 0.75 0.8 1"/>
    </default>
    <default class="right_link">
      <geom type="capsule" contype="4" conaffinity="10" condim="1" rgba="0.75 0.75 0.8 1"/>
    </default>
    <default class="visual">
      <geom contype="0" conaffinity="0" group="2" density="0" rgba="0.8 0.8 0.85 1"/>
    </default>
    <default class="touch_site">
      <site type="box" size="0.11 0.06 0.015" pos="0.03 0 -0.1" rgba="1 0 0 0.2" group="4"/>
    </default>
  </default>

  <worldbody>
    <body name="PELVIS_S" pos="0 0 0.81">
      <freejoint name="root"/>
      <inertial pos="-0.01 0 0.034" mass="10" diaginertia="0.08958333333333333 0.08958333333333333 0.11249999999999999"/>
      <site name="imu" size="0.01"/>
      <geom name="pelvis_vis" class="visual" type="box" size="0.09 0.13 0.06" pos="-0.01 0 0.03"/>

      <!-- right leg -->
      <body name="R_HIP_P_S" pos="0 -0.096 0">
        <inertial pos="0 0 0" mass="1" diaginertia="0.00196 0.00196 0.00196"/>
        <joint name="R_HIP_P" class="leg" axis="0 1 0" range="-2.0944 0.785398" armature="0.1925"/>
        <body name="R_HIP_R_S">
          <inertial pos="0 0 0" mass="1" diaginertia="0.00196 0.00196 0.00196"/>
          <joint name="R_HIP_R" class="leg" axis="1 0 0" range="-0.785398 0.349066" armature="0.1813"/>
          <geom name="R_HIP_R_col" class="right_link" size="0.05" fromto="0 0 0 0 0 -0.06" conaffinity="2"/>
          <body name="R_HIP_Y_S">
            <inertial pos="0.01 0 -0.22" quat="0.707107 0 0 0.707107" mass="3" diaginertia="0.034525 0.031925 0.00865"/>
            <joint name="R_HIP_Y" class="leg" axis="0 0 1" range="-0.523599 0.785398" armature="0.1237"/>
            <geom name="R_THIGH_col" class="right_link" size="0.06" fromto="0 0 -0.09 -0.02 0 -0.33"/>
            <body name="R_KNEE_S" pos="-0.02 0 -0.389">
              <inertial pos="0.04 0 -0.16" quat="0.707107 0 0 0.707107" mass="3" diaginertia="0.034525 0.031925 0.00865"/>
              <joint name="R_KNEE" class="leg" axis="0 1 0" range="0 2.61799" armature="0.1305"/>
              <geom name="R_SHANK_col" class="right_link" size="0.05" fromto="0 0 -0.04 0.04 0 -0.30"/>
              <body name="R_ANKLE_R_S" pos="0.04 0 -0.357">
                <inertial pos="0 0 0" mass="1" diaginertia="0.00064 0.00064 0.00064"/>
                <joint name="R_ANKLE_R" class="leg" axis="1 0 0" range="-0.610865 0.785398" armature="0.0653"/>
                <body name="R_ANKLE_P_S">
                  <inertial pos="0.03 0 -0.07" quat="0 0.707107 0 0.707107" mass="1.5" diaginertia="0.00621667 0.00561667 0.00141667"/>
                  <joint name="R_ANKLE_P" class="leg" axis="0 1 0" range="-1.48353 0.959931" armature="0.1337"/>
                  <geom name="R_FOOT" class="foot"/>
                  <geom name="R_FOOT_bumper" class="bumper"/>
                  <site name="rf_force" class="touch_site"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>

      <!-- left leg -->
      <body name="L_HIP_P_S" pos="0 0.096 0">
        <inertial pos="0 0 0" mass="1" diaginertia="0.00196 0.00196 0.00196"/>
        <joint name="L_HIP_P" class="leg" axis="0 1 0" range="-2.0944 0.785398" armature="0.1925"/>
        <body name="L_HIP_R_S">
          <inertial pos="0 0 0" mass="1" diaginertia="0.00196 0.00196 0.00196"/>
          <joint name="L_HIP_R" class="leg" axis="1 0 0" range="-0.349066 0.785398" armature="0.1813"/>
          <geom name="L_HIP_R_col" class="left_link" size="0.05" fromto="0 0 0 0 0 -0.06" conaffinity="4"/>
          <body name="L_HIP_Y_S">
            <inertial pos="0.01 0 -0.22" quat="0.707107 0 0 0.707107" mass="3" diaginertia="0.034525 0.031925 0.00865"/>
            <joint name="L_HIP_Y" class="leg" axis="0 0 1" range="-0.785398 0.523599" armature="0.1237"/>
            <geom name="L_THIGH_col" class="left_link" size="0.06" fromto="0 0 -0.09 -0.02 0 -0.33"/>
            <body name="L_KNEE_S" pos="-0.02 0 -0.389">
              <inertial pos="0.04 0 -0.16" quat="0.707107 0 0 0.707107" mass="3" diaginertia="0.034525 0.031925 0.00865"/>
              <joint name="L_KNEE" class="leg" axis="0 1 0" range="0 2.61799" armature="0.1305"/>
              <geom name="L_SHANK_col" class="left_link" size="0.05" fromto="0 0 -0.04 0.04 0 -0.30"/>
              <body name="L_ANKLE_R_S" pos="0.04 0 -0.357">
                <inertial pos="0 0 0" mass="1" diaginertia="0.00064 0.00064 0.00064"/>
                <joint name="L_ANKLE_R" class="leg" axis="1 0 0" range="-0.785398 0.610865" armature="0.0653"/>
                <body name="L_ANKLE_P_S">
                  <inertial pos="0.03 0 -0.07" quat="0 0.707107 0 0.707107" mass="1.5" diaginertia="0.00621667 0.00561667 0.00141667"/>
                  <joint name="L_ANKLE_P" class="leg" axis="0 1 0" range="-1.48353 0.959931" armature="0.1337"/>
                  <geom name="L_FOOT" class="foot"/>
                  <geom name="L_FOOT_bumper" class="bumper"/>
                  <site name="lf_force" class="touch_site"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>

      <!-- welded upper body: waist, chest, head -->
      <body name="WAIST_Y_S" pos="0 0 0.192">
        <inertial pos="0 0 -0.07" quat="0.5 0.5 -0.5 0.5" mass="1" diaginertia="0.0032 0.00173333 0.00173333"/>
        <body name="WAIST_P_S">
          <inertial pos="0 0 0" mass="1" diaginertia="0.00245 0.002425 0.002425"/>
          <body name="WAIST_R_S">
            <inertial pos="0.02 0 0.24" quat="0.707107 0.707107 0 0" mass="10" diaginertia="0.157083 0.136667 0.101083"/>
            <geom name="waist_vis" class="visual" type="capsule" size="0.07" fromto="0 0 -0.12 0 0 0.02"/>
            <geom name="chest_vis" class="visual" type="box" size="0.12 0.17 0.17" pos="0.01 0 0.25"/>
            <body name="NECK_Y_S" pos="-0.003 0 0.453">
              <inertial pos="0 0 -0.05" mass="0.5" diaginertia="0.000729167 0.000729167 0.000625"/>
              <body name="NECK_R_S">
                <inertial pos="0 0 0" mass="0.5" diaginertia="0.0005 0.0005 0.0005"/>
                <body name="NECK_P_S">
                  <inertial pos="0.01 0 0.11" mass="2" diaginertia="0.00968 0.00968 0.00968"/>
                  <site name="head" size="0.02"/>
                  <geom name="neck_vis" class="visual" type="capsule" size="0.04" fromto="0 0 -0.06 0 0 0.04"/>
                  <geom name="head_vis" class="visual" type="sphere" size="0.11" pos="0.01 0 0.12"/>
                </body>
              </body>
            </body>

            <!-- right arm -->
            <body name="R_SHOULDER_P_S" pos="0 -0.24 0.33" euler="0 -0.052 0">
              <inertial pos="0 0 0" mass="1" diaginertia="0.00196 0.00196 0.00196"/>
              <body name="R_SHOULDER_R_S" euler="-0.17 0 0">
                <inertial pos="0 0 0" mass="1" diaginertia="0.00196 0.00196 0.00196"/>
                <body name="R_SHOULDER_Y_S">
                  <inertial pos="-0.01 0 -0.19" quat="0.707107 0 0 0.707107" mass="2" diaginertia="0.0146 0.01365 0.00635"/>
                  <geom name="R_upper_arm_vis" class="visual" type="capsule" size="0.05" fromto="0 0 0 0.004 0 -0.28"/>
                  <body name="R_ELBOW_P_S" pos="0.004 0 -0.305" euler="0 -0.524 0">
                    <inertial pos="-0.02 0 -0.1" mass="1" diaginertia="0.010675 0.010675 0.0027"/>
                    <geom name="R_forearm_vis" class="visual" type="capsule" size="0.04" fromto="0 0 0 -0.004 0 -0.22"/>
                    <body name="R_ELBOW_Y_S" pos="-0.004 0 -0.239">
                      <inertial pos="0 0 0" mass="1" diaginertia="0.00064 0.00064 0.00064"/>
                      <body name="R_WRIST_R_S">
                        <inertial pos="0 0 0" mass="0.5" diaginertia="0.00032 0.00032 0.00032"/>
                        <body name="R_WRIST_Y_S">
                          <inertial pos="0 0.01 -0.06" quat="0.707107 0 0 0.707107" mass="0.5" diaginertia="0.0007625 0.0004625 0.0004625"/>
                          <geom name="R_hand_vis" class="visual" type="box" size="0.03 0.045 0.06" pos="0 0 -0.08"/>
                          <body name="R_UTHUMB_S" pos="0 0.033 -0.084">
                            <inertial pos="0 0 -0.015" mass="0.2" diaginertia="6.16667e-05 6.16667e-05 2.66667e-05"/>
                            <body name="R_LTHUMB_S" pos="0 0 -0.045">
                              <inertial pos="0 0 -0.015" mass="0.2" diaginertia="6.16667e-05 6.16667e-05 2.66667e-05"/>
                            </body>
                          </body>
                          <body name="R_UINDEX_S" pos="0.025 -0.016 -0.084">
                            <inertial pos="0 0 -0.015" mass="0.2" diaginertia="6.16667e-05 6.16667e-05 2.66667e-05"/>
                            <body name="R_LINDEX_S" pos="0 0 -0.045">
                              <inertial pos="0 0 -0.015" mass="0.2" diaginertia="6.16667e-05 6.16667e-05 2.66667e-05"/>
                            </body>
                          </body>
                          <body name="R_ULITTLE_S" pos="-0.025 -0.016 -0.084">
                            <inertial pos="0 0 -0.015" mass="0.2" diaginertia="6.16667e-05 6.16667e-05 2.66667e-05"/>
                            <body name="R_LLITTLE_S" pos="0 0 -0.045">
                              <inertial pos="0 0 -0.015" mass="0.2" diaginertia="6.16667e-05 6.16667e-05 2.66667e-05"/>
                            </body>
                          </body>
                        </body>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>

            <!-- left arm -->
            <body name="L_SHOULDER_P_S" pos="0 0.24 0.33" euler="0 -0.052 0">
              <inertial pos="0 0 0" mass="1" diaginertia="0.00196 0.00196 0.00196"/>
              <body name="L_SHOULDER_R_S" euler="0.17 0 0">
                <inertial pos="0 0 0" mass="1" diaginertia="0.00196 0.00196 0.00196"/>
                <body name="L_SHOULDER_Y_S">
                  <inertial pos="-0.01 0 -0.19" quat="0.707107 0 0 0.707107" mass="2" diaginertia="0.0146 0.01365 0.00635"/>
                  <geom name="L_upper_arm_vis" class="visual" type="capsule" size="0.05" fromto="0 0 0 0.004 0 -0.28"/>
                  <body name="L_ELBOW_P_S" pos="0.004 0 -0.305" euler="0 -0.524 0">
                    <inertial pos="-0.02 0 -0.1" mass="1" diaginertia="0.010675 0.010675 0.0027"/>
                    <geom name="L_forearm_vis" class="visual" type="capsule" size="0.04" fromto="0 0 0 -0.004 0 -0.22"/>
                    <body name="L_ELBOW_Y_S" pos="-0.004 0 -0.239">
                      <inertial pos="0 0 0" mass="1" diaginertia="0.00064 0.00064 0.00064"/>
                      <body name="L_WRIST_R_S">
                        <inertial pos="0 0 0" mass="0.5" diaginertia="0.00032 0.00032 0.00032"/>
                        <body name="L_WRIST_Y_S">
                          <inertial pos="0 -0.01 -0.06" quat="0.707107 0 0 0.707107" mass="0.5" diaginertia="0.0007625 0.0004625 0.0004625"/>
                          <geom name="L_hand_vis" class="visual" type="box" size="0.03 0.045 0.06" pos="0 0 -0.08"/>
                          <body name="L_UTHUMB_S" pos="0 -0.033 -0.084">
                            <inertial pos="0 0 -0.015" mass="0.2" diaginertia="6.16667e-05 6.16667e-05 2.66667e-05"/>
                            <body name="L_LTHUMB_S" pos="0 0 -0.045">
                              <inertial pos="0 0 -0.015" mass="0.2" diaginertia="6.16667e-05 6.16667e-05 2.66667e-05"/>
                            </body>
                          </body>
                          <body name="L_UINDEX_S" pos="0.025 0.016 -0.084">
                            <inertial pos="0 0 -0.015" mass="0.2" diaginertia="6.16667e-05 6.16667e-05 2.66667e-05"/>
                            <body name="L_LINDEX_S" pos="0 0 -0.045">
                              <inertial pos="0 0 -0.015" mass="0.2" diaginertia="6.16667e-05 6.16667e-05 2.66667e-05"/>
                            </body>
                          </body>
                          <body name="L_ULITTLE_S" pos="-0.025 0.016 -0.084">
                            <inertial pos="0 0 -0.015" mass="0.2" diaginertia="6.16667e-05 6.16667e-05 2.66667e-05"/>
                            <body name="L_LLITTLE_S" pos="0 0 -0.045">
                              <inertial pos="0 0 -0.015" mass="0.2" diaginertia="6.16667e-05 6.16667e-05 2.66667e-05"/>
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
      </body>
    </body>
  </worldbody>

  <!-- PD position servos: tau = kp (ctrl - q) - kd qdot (SPEC section 2) -->
  <actuator>
    <general name="R_HIP_P" joint="R_HIP_P" class="leg" gainprm="200" biasprm="0 -200 -20"/>
    <general name="R_HIP_R" joint="R_HIP_R" class="leg" gainprm="200" biasprm="0 -200 -20"/>
    <general name="R_HIP_Y" joint="R_HIP_Y" class="leg" gainprm="200" biasprm="0 -200 -20"/>
    <general name="R_KNEE" joint="R_KNEE" class="leg" gainprm="250" biasprm="0 -250 -25"/>
    <general name="R_ANKLE_R" joint="R_ANKLE_R" class="leg" gainprm="80" biasprm="0 -80 -8"/>
    <general name="R_ANKLE_P" joint="R_ANKLE_P" class="leg" gainprm="80" biasprm="0 -80 -8"/>
    <general name="L_HIP_P" joint="L_HIP_P" class="leg" gainprm="200" biasprm="0 -200 -20"/>
    <general name="L_HIP_R" joint="L_HIP_R" class="leg" gainprm="200" biasprm="0 -200 -20"/>
    <general name="L_HIP_Y" joint="L_HIP_Y" class="leg" gainprm="200" biasprm="0 -200 -20"/>
    <general name="L_KNEE" joint="L_KNEE" class="leg" gainprm="250" biasprm="0 -250 -25"/>
    <general name="L_ANKLE_R" joint="L_ANKLE_R" class="leg" gainprm="80" biasprm="0 -80 -8"/>
    <general name="L_ANKLE_P" joint="L_ANKLE_P" class="leg" gainprm="80" biasprm="0 -80 -8"/>
  </actuator>

  <sensor>
    <touch name="rf_touch" site="rf_force"/>
    <touch name="lf_touch" site="lf_force"/>
  </sensor>
</mujoco>
