<mujoco model="handroid_hand_fixed">
  <compiler angle="radian"/>

  <option impratio="10" integrator="implicitfast" cone="elliptic"/>

  <size nkey="1"/>

  <visual>
    <global offwidth="1280" offheight="720"/>
  </visual>

  <asset>
    <texture type="2d" colorspace="auto" name="grid" builtin="checker" rgb1="0.82 0.84 0.86" rgb2="0.7 0.72 0.75" width="256" height="256"/>
    <material name="grid" texture="grid" texrepeat="8 8"/>
  </asset>

  <worldbody>
    <geom name="floor" size="2 2 0.05" type="plane" conaffinity="2" friction="1 0.01 0.001" material="grid"/>
    <light name="sun" castshadow="false" pos="0.5 -0.5 2" dir="-0.19245 0.19245 -0.96225"/>
    <body name="hand_stand" pos="0 0 0.25">
      <geom name="hand_stand_geom" size="0.015 0.11" pos="0 0 -0.135" type="cylinder" contype="0" conaffinity="0" rgba="0.3 0.3 0.3 1"/>
      <body name="handroid_torso" quat="0.707107 0 -0.707107 0">
        <geom name="torso_geom" size="0.022 0.04 0.045" type="box" contype="2" conaffinity="5" rgba="0.35 0.35 0.38 1" mass="0.6"/>
        <site name="imu_torso"/>
        <site name="flange_plate" size="0.004" pos="-0.022 0 0" quat="0.5 -0.5 0.5 -0.5"/>
        <body name="m1_abd_link" pos="0 0 0.045">
          <joint name="m1_abd" range="-0.9 0.9" armature="0.003" axis="1 0 0" limited="true"/>
          <geom name="m1_abd_geom" size="0.01 0.005" pos="0 0 0.005" quat="0 1 0 0" type="capsule" contype="2" rgba="0.9 0.55 0.2 1" mass="0.025"/>
          <body name="m1_flex1_link" pos="0 0 0.01">
            <joint name="m1_flex1" range="-0.8 1.6" armature="0.003" axis="0 1 0" limited="true"/>
            <geom name="m1_flex1_geom" size="0.01 0.005" pos="0 0 0.005" quat="0 1 0 0" type="capsule" contype="2" rgba="0.9 0.55 0.2 1" mass="0.025"/>
            <body name="m1_flex2_link" pos="0 0 0.01">
              <joint name="m1_flex2" range="-0.8 1.6" armature="0.003" axis="0 1 0" limited="true"/>
              <geom name="m1_flex2_geom" size="0.01 0.005" pos="0 0 0.005" quat="0 1 0 0" type="capsule" contype="2" rgba="0.9 0.55 0.2 1" mass="0.025"/>
              <body name="m1_flex3_link" pos="0 0 0.01">
                <joint name="m1_flex3" range="-0.8 1.6" armature="0.003" axis="0 1 0" limited="true"/>
                <geom name="m1_flex3_geom" size="0.016 0.017 0.013" pos="0 0 0.013" type="box" contype="6" conaffinity="5" rgba="0.9 0.55 0.2 1" mass="0.045"/>
                <site name="tip_m1" size="0.004" pos="0 0 0.026"/>
              </body>
            </body>
          </body>
        </body>
        <body name="m6_slide_ii_carriage" pos="0 0.046 0.033">
          <joint name="m6_slide_ii" type="slide" range="0 0.075" armature="46.875" axis="0 0 -1" limited="true"/>
          <geom name="m6_slide_ii_geom" size="0.012 0.006 0.01" type="box" contype="2" rgba="0.35 0.35 0.38 1" mass="0.02"/>
          <body name="m2_abd_link" pos="0 0.012 0">
            <joint name="m2_abd" range="-0.5 1.7" armature="0.003" axis="1 0 0" limited="true"/>
            <geom name="m2_abd_geom" size="0.011 0.006" pos="0 0 -0.006" type="capsule" contype="2" rgba="0.25 0.55 0.9 1" mass="0.03"/>
            <body name="m2_flex1_link" pos="0 0 -0.012">
              <joint name="m2_flex1" range="-2.6 2.6" armature="0.003" axis="0 -1 0" limited="true"/>
              <geom name="m2_flex1_geom" size="0.01 0.0225" pos="0 0 -0.0225" type="capsule" contype="2" rgba="0.25 0.55 0.9 1" mass="0.04"/>
              <body name="m2_flex2_link" pos="0 0 -0.045">
                <joint name="m2_flex2" range="-0.3 2.2" armature="0.003" axis="0 -1 0" limited="true"/>
                <geom name="m2_flex2_geom" size="0.009 0.02" pos="0 0 -0.02" type="capsule" contype="2" rgba="0.25 0.55 0.9 1" mass="0.035"/>
                <body name="m2_flex3_link" pos="0 0 -0.04">
                  <joint name="m2_flex3" range="-1.6 1.6" armature="0.003" axis="0 -1 0" limited="true"/>
                  <geom name="m2_flex3_geom" size="0.009 0.014" pos="0 0 -0.014" type="capsule" contype="6" conaffinity="5" rgba="0.25 0.55 0.9 1" mass="0.025"/>
                  <site name="tip_m2" size="0.004" pos="0 0 -0.028"/>
                </body>
              </body>
            </body>
          </body>
        </body>
        <body name="m6_slide_v_carriage" pos="0 -0.046 0.033">
          <joint name="m6_slide_v" type="slide" range="0 0.075" armature="46.875" axis="0 0 -1" limited="true"/>
          <geom name="m6_slide_v_geom" size="0.012 0.006 0.01" type="box" contype="2" rgba="0.35 0.35 0.38 1" mass="0.02"/>
          <body name="m5_abd_link" pos="0 -0.012 0">
            <joint name="m5_abd" range="-1.7 0.5" armature="0.003" axis="1 0 0" limited="true"/>
            <geom name="m5_abd_geom" size="0.011 0.006" pos="0 0 -0.006" type="capsule" contype="2" rgba="0.55 0.45 0.9 1" mass="0.03"/>
            <body name="m5_flex1_link" pos="0 0 -0.012">
              <joint name="m5_flex1" range="-2.6 2.6" armature="0.003" axis="0 -1 0" limited="true"/>
              <geom name="m5_flex1_geom" size="0.01 0.0225" pos="0 0 -0.0225" type="capsule" contype="2" rgba="0.55 0.45 0.9 1" mass="0.04"/>
              <body name="m5_flex2_link" pos="0 0 -0.045">
                <joint name="m5_flex2" range="-0.3 2.2" armature="0.003" axis="0 -1 0" limited="true"/>
                <geom name="m5_flex2_geom" size="0.009 0.02" pos="0 0 -0.02" type="capsule" contype="2" rgba="0.55 0.45 0.9 1" mass="0.035"/>
                <body name="m5_flex3_link" pos="0 0 -0.04">
                  <joint name="m5_flex3" range="-1.6 1.6" armature="0.003" axis="0 -1 0" limited="true"/>
                  <geom name="m5_flex3_geom" size="0.009 0.014" pos="0 0 -0.014" type="capsule" contype="6" conaffinity="5" rgba="0.55 0.45 0.9 1" mass="0.025"/>
                  <site name="tip_m5" size="0.004" pos="0 0 -0.028"/>
                </body>
              </body>
            </body>
          </body>
        </body>
        <body name="m7_yaw_link" pos="0 0 -0.045">
          <joint name="m7_yaw" range="-1 1" armature="0.003" limited="true"/>
          <geom name="m7_yaw_geom" size="0.018 0.035 0.008" pos="0 0 -0.01" type="box" contype="2" rgba="0.6 0.6 0.62 1" mass="0.06"/>
          <body name="m3_abd_link" pos="0 0.022 -0.02">
            <joint name="m3_abd" range="-0.5 0.8" armature="0.005" axis="1 0 0" limited="true"/>
            <geom name="m3_abd_geom" size="0.012 0.01" pos="0 0 -0.01" type="capsule" contype="2" rgba="0.3 0.75 0.4 1" mass="0.07"/>
            <body name="m3_flex1_link" pos="0 0 -0.02">
              <joint name="m3_flex1" range="-1.5 2" armature="0.008" axis="0 -1 0" limited="true"/>
              <geom name="m3_flex1_geom" size="0.013 0.01" pos="0 0 -0.01" type="capsule" contype="2" rgba="0.3 0.75 0.4 1" mass="0.1"/>
              <body name="m3_twist_link" pos="0 0 -0.02">
                <joint name="m3_twist" range="-0.8 0.8" armature="0.003" limited="true"/>
                <geom name="m3_twist_geom" size="0.012 0.02" pos="0 0 -0.02" type="capsule" contype="2" rgba="0.3 0.75 0.4 1" mass="0.09"/>
                <body name="m3_flex2_link" pos="0 0 -0.04">
                  <joint name="m3_flex2" range="-2.3 1.8" armature="0.005" axis="0 -1 0" limited="true"/>
                  <geom name="m3_flex2_geom" size="0.011 0.0275" pos="0 0 -0.0275" type="capsule" contype="2" rgba="0.3 0.75 0.4 1" mass="0.08"/>
                  <body name="m3_flex3_link" pos="0 0 -0.055">
                    <joint name="m3_flex3" range="-1.4 1.6" armature="0.008" axis="0 -1 0" limited="true"/>
                    <geom name="m3_flex3_geom" size="0.012 0.006" pos="0 0 -0.006" type="capsule" contype="2" rgba="0.3 0.75 0.4 1" mass="0.09"/>
                    <body name="m3_roll_link" pos="0 0 -0.012">
                      <joint name="m3_roll" range="-0.6 0.6" armature="0.003" axis="1 0 0" limited="true"/>
                      <geom name="m3_roll_geom" size="0.024 0.014 0.0045" pos="0.006 0 -0.0145" type="box" contype="6" conaffinity="5" rgba="0.3 0.75 0.4 1" mass="0.055"/>
                      <site name="tip_m3" size="0.004" pos="0.006 0 -0.019"/>
                      <site name="imu_m3_tip" size="0.004" pos="0 0 -0.01"/>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
          <body name="m4_abd_link" pos="0 -0.022 -0.02">
            <joint name="m4_abd" range="-0.8 0.5" armature="0.005" axis="1 0 0" limited="true"/>
            <geom name="m4_abd_geom" size="0.012 0.01" pos="0 0 -0.01" type="capsule" contype="2" rgba="0.8 0.35 0.6 1" mass="0.07"/>
            <body name="m4_flex1_link" pos="0 0 -0.02">
              <joint name="m4_flex1" range="-1.5 2" armature="0.008" axis="0 -1 0" limited="true"/>
              <geom name="m4_flex1_geom" size="0.013 0.01" pos="0 0 -0.01" type="capsule" contype="2" rgba="0.8 0.35 0.6 1" mass="0.1"/>
              <body name="m4_twist_link" pos="0 0 -0.02">
                <joint name="m4_twist" range="-0.8 0.8" armature="0.003" limited="true"/>
                <geom name="m4_twist_geom" size="0.012 0.02" pos="0 0 -0.02" type="capsule" contype="2" rgba="0.8 0.35 0.6 1" mass="0.09"/>
                <body name="m4_flex2_link" pos="0 0 -0.04">
                  <joint name="m4_flex2" range="-2.3 1.8" armature="0.005" axis="0 -1 0" limited="true"/>
                  <geom name="m4_flex2_geom" size="0.011 0.0275" pos="0 0 -0.0275" type="capsule" contype="2" rgba="0.8 0.35 0.6 1" mass="0.08"/>
                  <body name="m4_flex3_link" pos="0 0 -0.055">
                    <joint name="m4_flex3" range="-1.4 1.6" armature="0.008" axis="0 -1 0" limited="true"/>
                    <geom name="m4_flex3_geom" size="0.012 0.006" pos="0 0 -0.006" type="capsule" contype="2" rgba="0.8 0.35 0.6 1" mass="0.09"/>
                    <body name="m4_roll_link" pos="0 0 -0.012">
                      <joint name="m4_roll" range="-0.6 0.6" armature="0.003" axis="1 0 0" limited="true"/>
                      <geom name="m4_roll_geom" size="0.024 0.014 0.0045" pos="0.006 0 -0.0145" type="box" contype="6" conaffinity="5" rgba="0.8 0.35 0.6 1" mass="0.055"/>
                      <site name="tip_m4" size="0.004" pos="0.006 0 -0.019"/>
                      <site name="imu_m4_tip" size="0.004" pos="0 0 -0.01"/>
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

  <actuator>
    <general name="m1_abd" joint="m1_abd" ctrlrange="-0.9 0.9" ctrllimited="true" forcelimited="true" actlimited="false" forcerange="-0.68 0.68" dyntype="dcmotor" dynprm="0" actearly="true" gaintype="dcmotor" input="pos" biastype="dcmotor" gainprm="32.5792 1.84615 0 0 4 0 0.1 12"/>
    <general name="m1_flex1" joint="m1_flex1" ctrlrange="-0.8 1.6" ctrllimited="true" forcelimited="true" actlimited="false" forcerange="-0.68 0.68" dyntype="dcmotor" dynprm="0" actearly="true" gaintype="dcmotor" input="pos" biastype="dcmotor" gainprm="32.5792 1.84615 0 0 4 0 0.1 12"/>
    <general name="m1_flex2" joint="m1_flex2" ctrlrange="-0.8 1.6" ctrllimited="true" forcelimited="true" actlimited="false" forcerange="-0.68 0.68" dyntype="dcmotor" dynprm="0" actearly="true" gaintype="dcmotor" input="pos" biastype="dcmotor" gainprm="32.5792 1.84615 0 0 4 0 0.1 12"/>
    <general name="m1_flex3" joint="m1_flex3" ctrlrange="-0.8 1.6" ctrllimited="true" forcelimited="true" actlimited="false" forcerange="-0.68 0.68" dyntype="dcmotor" dynprm="0" actearly="true" gaintype="dcmotor" input="pos" biastype="dcmotor" gainprm="32.5792 1.84615 0 0 4 0 0.1 12"/>
    <general name="m2_abd" joint="m2_abd" ctrlrange="-0.5 1.7" ctrllimited="true" forcelimited="true" actlimited="false" forcerange="-0.68 0.68" dyntype="dcmotor" dynprm="0" actearly="true" gaintype="dcmotor" input="pos" biastype="dcmotor" gainprm="32.5792 1.84615 0 0 4 0 0.1 12"/>
    <general name="m2_flex1" joint="m2_flex1" ctrlrange="-2.6 2.6" ctrllimited="true" forcelimited="true" actlimited="false" forcerange="-0.68 0.68" dyntype="dcmotor" dynprm="0" actearly="true" gaintype="dcmotor" input="pos" biastype="dcmotor" gainprm="32.5792 1.84615 0 0 4 0 0.1 12"/>
    <general name="m2_flex2" joint="m2_flex2" ctrlrange="-0.3 2.2" ctrllimited="true" forcelimited="true" actlimited="false" forcerange="-0.68 0.68" dyntype="dcmotor" dynprm="0" actearly="true" gaintype="dcmotor" input="pos" biastype="dcmotor" gainprm="32.5792 1.84615 0 0 4 0 0.1 12"/>
    <general name="m2_flex3" joint="m2_flex3" ctrlrange="-1.6 1.6" ctrllimited="true" forcelimited="true" actlimited="false" forcerange="-0.68 0.68" dyntype="dcmotor" dynprm="0" actearly="true" gaintype="dcmotor" input="pos" biastype="dcmotor" gainprm="32.5792 1.84615 0 0 4 0 0.1 12"/>
    <general name="m6_slide_ii" joint="m6_slide_ii" ctrlrange="0 0.075" ctrllimited="true" forcelimited="true" actlimited="false" forcerange="-85 85" dyntype="dcmotor" dynprm="0" actearly="true" gaintype="dcmotor" input="pos" biastype="dcmotor" gainprm="32.5792 230.769 0 0 62500 0 1562.5 12"/>
    <general name="m3_abd" joint="m3_abd" ctrlrange="-0.5 0.8" ctrllimited="true" forcelimited="true" actlimited="false" forcerange="-1.09 1.09" dyntype="dcmotor" dynprm="0" actearly="true" gaintype="dcmotor" input="pos" biastype="dcmotor" gainprm="19.428 1.76471 0 0 8 0 0.2 12"/>
    <general name="m3_flex1" joint="m3_flex1" ctrlrange="-1.5 2" ctrllimited="true" forcelimited="true" actlimited="false" forcerange="-1.94 1.94" dyntype="dcmotor" dynprm="0" actearly="true" gaintype="dcmotor" input="pos" biastype="dcmotor" gainprm="9.76668 1.57895 0 0 12 0 0.3 12"/>
    <general name="m3_twist" joint="m3_twist" ctrlrange="-0.8 0.8" ctrllimited="true" forcelimited="true" actlimited="false" forcerange="-0.68 0.68" dyntype="dcmotor" dynprm="0" actearly="true" gaintype="dcmotor" input="pos" biastype="dcmotor" gainprm="32.5792 1.84615 0 0 4 0 0.1 12"/>
    <general name="m3_flex2" joint="m3_flex2" ctrlrange="-2.3 1.8" ctrllimited="true" forcelimited="true" actlimited="false" forcerange="-1.09 1.09" dyntype="dcmotor" dynprm="0" actearly="true" gaintype="dcmotor" input="pos" biastype="dcmotor" gainprm="19.428 1.76471 0 0 8 0 0.2 12"/>
    <general name="m3_flex3" joint="m3_flex3" ctrlrange="-1.4 1.6" ctrllimited="true" forcelimited="true" actlimited="false" forcerange="-1.94 1.94" dyntype="dcmotor" dynprm="0" actearly="true" gaintype="dcmotor" input="pos" biastype="dcmotor" gainprm="9.76668 1.57895 0 0 12 0 0.3 12"/>
    <general name="m3_roll" joint="m3_roll" ctrlrange="-0.6 0.6" ctrllimited="true" forcelimited="true" actlimited="false" forcerange="-0.68 0.68" dyntype="dcmotor" dynprm="0" actearly="true" gaintype="dcmotor" input="pos" biastype="dcmotor" gainprm="32.5792 1.84615 0 0 4 0 0.1 12"/>
    <general name="m4_abd" joint="m4_abd" ctrlrange="-0.8 0.5" ctrllimited="true" forcelimited="true" actlimited="false" forcerange="-1.09 1.09" dyntype="dcmotor" dynprm="0" actearly="true" gaintype="dcmotor" input="pos" biastype="dcmotor" gainprm="19.428 1.76471 0 0 8 0 0.2 12"/>
    <general name="m4_flex1" joint="m4_flex1" ctrlrange="-1.5 2" ctrllimited="true" forcelimited="true" actlimited="false" forcerange="-1.94 1.94" dyntype="dcmotor" dynprm="0" actearly="true" gaintype="dcmotor" input="pos" biastype="dcmotor" gainprm="9.76668 1.57895 0 0 12 0 0.3 12"/>
    <general name="m4_twist" joint="m4_twist" ctrlrange="-0.8 0.8" ctrllimited="true" forcelimited="true" actlimited="false" forcerange="-0.68 0.68" dyntype="dcmotor" dynprm="0" actearly="true" gaintype="dcmotor" input="pos" biastype="dcmotor" gainprm="32.5792 1.84615 0 0 4 0 0.1 12"/>
    <general name="m4_flex2" joint="m4_flex2" ctrlrange="-2.3 1.8" ctrllimited="true" forcelimited="true" actlimited="false" forcerange="-1.09 1.09" dyntype="dcmotor" dynprm="0" actearly="true" gaintype="dcmotor" input="pos" biastype="dcmotor" gainprm="19.428 1.76471 0 0 8 0 0.2 12"/>
    <general name="m4_flex3" joint="m4_flex3" ctrlrange="-1.4 1.6" ctrllimited="true" forcelimited="true" actlimited="false" forcerange="-1.94 1.94" dyntype="dcmotor" dynprm="0" actearly="true" gaintype="dcmotor" input="pos" biastype="dcmotor" gainprm="9.76668 1.57895 0 0 12 0 0.3 12"/>
    <general name="m4_roll" joint="m4_roll" ctrlrange="-0.6 0.6" ctrllimited="true" forcelimited="true" actlimited="false" forcerange="-0.68 0.68" dyntype="dcmotor" dynprm="0" actearly="true" gaintype="dcmotor" input="pos" biastype="dcmotor" gainprm="32.5792 1.84615 0 0 4 0 0.1 12"/>
    <general name="m5_abd" joint="m5_abd" ctrlrange="-1.7 0.5" ctrllimited="true" forcelimited="true" actlimited="false" forcerange="-0.68 0.68" dyntype="dcmotor" dynprm="0" actearly="true" gaintype="dcmotor" input="pos" biastype="dcmotor" gainprm="32.5792 1.84615 0 0 4 0 0.1 12"/>
    <general name="m5_flex1" joint="m5_flex1" ctrlrange="-2.6 2.6" ctrllimited="true" forcelimited="true" actlimited="false" forcerange="-0.68 0.68" dyntype="dcmotor" dynprm="0" actearly="true" gaintype="dcmotor" input="pos" biastype="dcmotor" gainprm="32.5792 1.84615 0 0 4 0 0.1 12"/>
    <general name="m5_flex2" joint="m5_flex2" ctrlrange="-0.3 2.2" ctrllimited="true" forcelimited="true" actlimited="false" forcerange="-0.68 0.68" dyntype="dcmotor" dynprm="0" actearly="true" gaintype="dcmotor" input="pos" biastype="dcmotor" gainprm="32.5792 1.84615 0 0 4 0 0.1 12"/>
    <general name="m5_flex3" joint="m5_flex3" ctrlrange="-1.6 1.6" ctrllimited="true" forcelimited="true" actlimited="false" forcerange="-0.68 0.68" dyntype="dcmotor" dynprm="0" actearly="true" gaintype="dcmotor" input="pos" biastype="dcmotor" gainprm="32.5792 1.84615 0 0 4 0 0.1 12"/>
    <general name="m6_slide_v" joint="m6_slide_v" ctrlrange="0 0.075" ctrllimited="true" forcelimited="true" actlimited="false" forcerange="-85 85" dyntype="dcmotor" dynprm="0" actearly="true" gaintype="dcmotor" input="pos" biastype="dcmotor" gainprm="32.5792 230.769 0 0 62500 0 1562.5 12"/>
    <general name="m7_yaw" joint="m7_yaw" ctrlrange="-1 1" ctrllimited="true" forcelimited="true" actlimited="false" forcerange="-0.68 0.68" dyntype="dcmotor" dynprm="0" actearly="true" gaintype="dcmotor" input="pos" biastype="dcmotor" gainprm="32.5792 1.84615 0 0 4 0 0.1 12"/>
  </actuator>

  <sensor>
    <framequat objtype="site" objname="imu_torso" name="imu_torso_quat"/>
    <gyro site="imu_torso" name="imu_torso_gyro"/>
    <accelerometer site="imu_torso" name="imu_torso_acc"/>
    <framequat objtype="site" objname="imu_m3_tip" name="imu_m3_tip_quat"/>
    <gyro site="imu_m3_tip" name="imu_m3_tip_gyro"/>
    <accelerometer site="imu_m3_tip" name="imu_m3_tip_acc"/>
    <framequat objtype="site" objname="imu_m4_tip" name="imu_m4_tip_quat"/>
    <gyro site="imu_m4_tip" name="imu_m4_tip_gyro"/>
    <accelerometer site="imu_m4_tip" name="imu_m4_tip_acc"/>
  </sensor>

  <keyframe>
    <key name="home" qpos="0 0.15 0.15 0.1 0.075 0 0.1 0.1 0.1 0.075 0 0.1 0.1 0.1 0 0 0.1 0 0.1 0.1 0 0 0.1 0 0.1 0.1 0" ctrl="0 0.15 0.15 0.1 0 0.1 0.1 0.1 0.075 0 0.1 0 0.1 0.1 0 0 0.1 0 0.1 0.1 0 0 0.1 0.1 0.1 0.075 0"/>
  </keyframe>
</mujoco>
