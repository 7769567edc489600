<mujoco model="handroid_long_horizon">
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
    <geom name="box_goal_marker" size="0.1 0.0005" pos="0.4 0.55 0.0005" type="cylinder" contype="0" conaffinity="0" rgba="0.2 0.8 0.3 0.35"/>
    <geom name="dock_marker" size="0.04 0.0005" pos="0.55 0 0.0005" type="cylinder" contype="0" conaffinity="0" rgba="0.9 0.6 0.1 0.35"/>
    <light name="sun" castshadow="false" pos="0.5 -0.5 2" dir="-0.19245 0.19245 -0.96225"/>
    <body name="fr3_link0">
      <geom name="fr3_link0_collision0" size="0.06 0.07" pos="0 0 0.07" quat="0 1 0 0" type="cylinder" rgba="0.92 0.92 0.92 1" mass="1.8"/>
      <geom name="fr3_link0_collision1" size="0.05 0.04" pos="-0.07 0 0.03" quat="0.707107 0 -0.707107 0" type="capsule" rgba="0.92 0.92 0.92 1" mass="0.6"/>
      <body name="fr3_link1" pos="0 0 0.333" gravcomp="1">
        <joint name="fr3_joint1" range="-2.7437 2.7437" actuatorfrcrange="-87 87" actuatorgravcomp="true" armature="0.1" damping="5" limited="true" actuatorfrclimited="true"/>
        <geom name="fr3_link1_collision0" size="0.06 0.08" pos="0 0 -0.11" quat="0 1 0 0" type="capsule" rgba="0.25 0.25 0.27 1" mass="2.2"/>
        <geom name="fr3_link1_collision1" size="0.06 0.06" quat="0.707107 0.707107 0 0" type="cylinder" rgba="0.25 0.25 0.27 1" mass="0.73"/>
        <body name="fr3_link2" quat="0.707107 -0.707107 0 0" gravcomp="1">
          <joint name="fr3_joint2" range="-1.7837 1.7837" actuatorfrcrange="-87 87" actuatorgravcomp="true" armature="0.1" damping="5" limited="true" actuatorfrclimited="true"/>
          <geom name="fr3_link2_collision0" size="0.06 0.06" quat="0 1 0 0" type="cylinder" rgba="0.92 0.92 0.92 1" mass="1.2"/>
          <geom name="fr3_link2_collision1" size="0.06 0.085" pos="0 -0.115 0" quat="0.707107 -0.707107 0 0" type="capsule" rgba="0.92 0.92 0.92 1" mass="1.74"/>
          <body name="fr3_link3" pos="0 -0.316 0" quat="0.707107 0.707107 0 0" gravcomp="1">
            <joint name="fr3_joint3" range="-2.9007 2.9007" actuatorfrcrange="-87 87" actuatorgravcomp="true" armature="0.1" damping="5" limited="true" actuatorfrclimited="true"/>
            <geom name="fr3_link3_collision0" size="0.055 0.05" pos="0 0 -0.06" quat="0 1 0 0" type="capsule" rgba="0.25 0.25 0.27 1" mass="1.5"/>
            <geom name="fr3_link3_collision1" size="0.055 0.05" pos="0.0825 0 0" quat="0.707107 -0.707107 0 0" type="cylinder" rgba="0.25 0.25 0.27 1" mass="0.74"/>
            <body name="fr3_link4" pos="0.0825 0 0" quat="0.707107 0.707107 0 0" gravcomp="1">
              <joint name="fr3_joint4" range="-3.0421 -0.1518" actuatorfrcrange="-87 87" actuatorgravcomp="true" armature="0.1" damping="5" limited="true" actuatorfrclimited="true"/>
              <geom name="fr3_link4_collision0" size="0.055 0.055" quat="0 1 0 0" type="cylinder" rgba="0.92 0.92 0.92 1" mass="1.2"/>
              <geom name="fr3_link4_collision1" size="0.055 0.0583095" pos="-0.03 0.08 0" quat="0.707107 0.606339 0.363803 0" type="capsule" rgba="0.92 0.92 0.92 1" mass="1.42"/>
              <body name="fr3_link5" pos="-0.0825 0.384 0" quat="0.707107 -0.707107 0 0" gravcomp="1">
                <joint name="fr3_joint5" range="-2.8065 2.8065" actuatorfrcrange="-12 12" actuatorgravcomp="true" armature="0.1" damping="5" limited="true" actuatorfrclimited="true"/>
                <geom name="fr3_link5_collision0" size="0.05 0.0813941" pos="0.015 0 -0.19" quat="0.0925414 0 0.995709 0" type="capsule" rgba="0.25 0.25 0.27 1" mass="2.33"/>
                <body name="fr3_link6" quat="0.707107 0.707107 0 0" gravcomp="1">
                  <joint name="fr3_joint6" range="0.5445 4.5169" actuatorfrcrange="-12 12" actuatorgravcomp="true" armature="0.1" damping="5" limited="true" actuatorfrclimited="true"/>
                  <geom name="fr3_link6_collision0" size="0.05 0.05" quat="0 1 0 0" type="cylinder" rgba="0.92 0.92 0.92 1" mass="1.1"/>
                  <geom name="fr3_link6_collision1" size="0.05 0.029" pos="0.059 0 0" quat="0.707107 0 -0.707107 0" type="capsule" rgba="0.92 0.92 0.92 1" mass="0.72"/>
                  <body name="fr3_link7" pos="0.088 0 0" quat="0.707107 0.707107 0 0" gravcomp="1">
                    <joint name="fr3_joint7" range="-3.0159 3.0159" actuatorfrcrange="-12 12" actuatorgravcomp="true" armature="0.1" damping="5" limited="true" actuatorfrclimited="true"/>
                    <geom name="fr3_link7_collision0" size="0.045 0.0535" pos="0 0 0.0535" quat="0 1 0 0" type="cylinder" rgba="0.25 0.25 0.27 1" mass="0.63"/>
                    <body name="fr3_flange" pos="0 0 0.107">
                      <geom name="electromagnet" size="0.03 0.006" pos="0 0 0.006" type="cylinder" contype="0" conaffinity="0" rgba="0.2 0.2 0.22 1" mass="0.15"/>
                      <site name="fr3_flange" size="0.01" rgba="1 0.3 0.1 1"/>
                      <site name="magnet_face" size="0.004" pos="0 0 0.012" quat="0.707107 0 0 0.707107"/>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
    <body name="handroid_torso" pos="0.5 0 0.5">
      <joint name="handroid_root" type="free"/>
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
    <body name="obstacle" pos="0.55 0.22 0">
      <geom name="obstacle_geom" size="0.05 0.05 0.1" pos="0 0 0.1" type="box" conaffinity="2" friction="0.8" rgba="0.55 0.25 0.22 1"/>
    </body>
    <body name="push_box" pos="0.95 0.55 0">
      <joint name="push_box_root" type="free"/>
      <geom name="push_box_0" size="0.09 0.09 0.003" pos="0 0 0.003" type="box" conaffinity="7" priority="1" friction="0.3" rgba="0.78 0.62 0.4 1" mass="0.0527344"/>
      <geom name="push_box_1" size="0.003 0.09 0.065" pos="0.087 0 0.065" type="box" conaffinity="7" priority="1" friction="0.3" rgba="0.78 0.62 0.4 1" mass="0.0380859"/>
      <geom name="push_box_2" size="0.003 0.09 0.065" pos="-0.087 0 0.065" type="box" conaffinity="7" priority="1" friction="0.3" rgba="0.78 0.62 0.4 1" mass="0.0380859"/>
      <geom name="push_box_3" size="0.084 0.003 0.065" pos="0 0.087 0.065" type="box" conaffinity="7" priority="1" friction="0.3" rgba="0.78 0.62 0.4 1" mass="0.0355469"/>
      <geom name="push_box_4" size="0.084 0.003 0.065" pos="0 -0.087 0.065" type="box" conaffinity="7" priority="1" friction="0.3" rgba="0.78 0.62 0.4 1" mass="0.0355469"/>
    </body>
    <body name="bottle" pos="0.36 -0.27 0">
      <joint name="bottle_root" type="free"/>
      <geom name="bottle_geom" size="0.025 0.06" pos="0 0 0.06" type="cylinder" conaffinity="7" condim="4" friction="0.6" rgba="0.25 0.6 0.85 1" mass="0.1"/>
    </body>
  </worldbody>

  <contact>
    <exclude body1="fr3_link0" body2="fr3_link1"/>
  </contact>

  <equality>
    <weld name="magnet_weld" body1="fr3_flange" body2="handroid_torso" relpose="0 0 0.034 0 0.707107 0 0.707107" solref="0.004"/>
  </equality>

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
    <general name="fr3_joint1" joint="fr3_joint1" ctrlrange="-2.7437 2.7437" ctrllimited="true" forcelimited="true" forcerange="-87 87" input="pos" biastype="affine" gainprm="4500" biasprm="0 -4500 -80"/>
    <general name="fr3_joint2" joint="fr3_joint2" ctrlrange="-1.7837 1.7837" ctrllimited="true" forcelimited="true" forcerange="-87 87" input="pos" biastype="affine" gainprm="4500" biasprm="0 -4500 -80"/>
    <general name="fr3_joint3" joint="fr3_joint3" ctrlrange="-2.9007 2.9007" ctrllimited="true" forcelimited="true" forcerange="-87 87" input="pos" biastype="affine" gainprm="3500" biasprm="0 -3500 -60"/>
    <general name="fr3_joint4" joint="fr3_joint4" ctrlrange="-3.0421 -0.1518" ctrllimited="true" forcelimited="true" forcerange="-87 87" input="pos" biastype="affine" gainprm="3500" biasprm="0 -3500 -60"/>
    <general name="fr3_joint5" joint="fr3_joint5" ctrlrange="-2.8065 2.8065" ctrllimited="true" forcelimited="true" forcerange="-12 12" input="pos" biastype="affine" gainprm="2000" biasprm="0 -2000 -25"/>
    <general name="fr3_joint6" joint="fr3_joint6" ctrlrange="0.5445 4.5169" ctrllimited="true" forcelimited="true" forcerange="-12 12" input="pos" biastype="affine" gainprm="2000" biasprm="0 -2000 -25"/>
    <general name="fr3_joint7" joint="fr3_joint7" ctrlrange="-3.0159 3.0159" ctrllimited="true" forcelimited="true" forcerange="-12 12" input="pos" biastype="affine" gainprm="2000" biasprm="0 -2000 -20"/>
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
    <key name="home" qpos="-1.2145 0.8684 1.0745 -2.0586 0.8421 1.9301 -2.3 0.550039 3.02997e-05 0.241969 0.707096 -1.66352e-05 9.54134e-05 0.707117 0 0.15 0.15 0.1 0.075 0 0.1 0.1 0.1 0.075 0 0.1 0.1 0.1 0 0 0.1 0 0.1 0.1 0 0 0.1 0 0.1 0.1 0 0.95 0.55 0 1 0 0 0 0.36 -0.27 0 1 0 0 0" ctrl="0 0.15 0.15 0.1 0 0.1 0.1 0.1 0.075 0 0.1 0 0.1 0.1 0 0 0.1 0 0.1 0.1 0 0 0.1 0.1 0.1 0.075 0 -1.2145 0.8684 1.0745 -2.0586 0.8421 1.9301 -2.3"/>
  </keyframe>
</mujoco>
