<!--
  KUKA LBR iiwa 14 R820, written for openad-gym from the published kinematics (design.md section 5):
  seven hinges about their local z axes, body offsets and orientations of the public models, the
  published link masses, and the real joint torque limits as actuator force limits. Collision and
  visual geometry are capsules and cylinders sized to the real links. Gravity compensation is on for
  every link, so the position servos only fight inertia and contacts. Servo gains kp 2000 N m/rad,
  kv 100 N m s/rad (about critically damped for the shoulder; kv 200 doubles the tracking lag).

  Collision classes: arm and gripper geoms use contype 2 / conaffinity 1 (they touch the world and
  objects, never themselves); table, floor and objects use contype 1 / conaffinity 3.
-->
<mujoco model="iiwa14">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="iiwa">
      <joint axis="0 0 1" armature="0.1" damping="0.5"/>
      <position kp="2000" kv="100" forcelimited="true"/>
      <default class="iiwa_col">
        <geom contype="2" conaffinity="1" group="0" rgba="0.92 0.45 0.1 1" friction="0.6"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="base" childclass="iiwa">
      <geom name="base_col" class="iiwa_col" type="cylinder" size="0.08 0.065" pos="0 0 0.065" mass="5.0"
            rgba="0.25 0.25 0.25 1"/>
      <body name="link1" pos="0 0 0.1575" gravcomp="1">
        <joint name="joint1" range="-2.96706 2.96706"/>
        <geom name="link1_col" class="iiwa_col" type="capsule" fromto="0 0 0.03 0 0 0.16" size="0.07" mass="5.76"/>
        <body name="link2" pos="0 0 0.2025" quat="0 0 0.7071067811865476 0.7071067811865476" gravcomp="1">
          <joint name="joint2" range="-2.0944 2.0944"/>
          <geom name="link2_col" class="iiwa_col" type="capsule" fromto="0 0.03 0 0 0.17 0" size="0.065" mass="6.35"/>
          <body name="link3" pos="0 0.2045 0" quat="0 0 0.7071067811865476 0.7071067811865476" gravcomp="1">
            <joint name="joint3" range="-2.96706 2.96706"/>
            <geom name="link3_col" class="iiwa_col" type="capsule" fromto="0 0 0.03 0 0 0.18" size="0.065" mass="3.5"/>
            <body name="link4" pos="0 0 0.2155" quat="0.7071067811865476 0.7071067811865476 0 0" gravcomp="1">
              <joint name="joint4" range="-2.0944 2.0944"/>
              <geom name="link4_col" class="iiwa_col" type="capsule" fromto="0 0.02 0 0 0.15 0" size="0.06" mass="3.5"/>
              <body name="link5" pos="0 0.1845 0" quat="0 0 0.7071067811865476 0.7071067811865476" gravcomp="1">
                <joint name="joint5" range="-2.96706 2.96706"/>
                <geom name="link5_col" class="iiwa_col" type="capsule" fromto="0 0 0.03 0 0 0.17" size="0.055" mass="3.5"/>
                <body name="link6" pos="0 0 0.2155" quat="0.7071067811865476 0.7071067811865476 0 0" gravcomp="1">
                  <joint name="joint6" range="-2.0944 2.0944"/>
                  <geom name="link6_col" class="iiwa_col" type="capsule" fromto="0 0 0 0 0.03 0" size="0.055" mass="1.8"/>
                  <body name="link7" pos="0 0.081 0" quat="0 0 0.7071067811865476 0.7071067811865476" gravcomp="1">
                    <joint name="joint7" range="-3.05433 3.05433"/>
                    <geom name="link7_col" class="iiwa_col" type="cylinder" fromto="0 0 0 0 0 0.04" size="0.045" mass="1.2"
                          rgba="0.3 0.3 0.3 1"/>
                    <site name="flange" pos="0 0 0.045" size="0.01" rgba="1 0 0 1" group="4"/>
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
    <position name="act1" class="iiwa" joint="joint1" ctrlrange="-2.96706 2.96706" forcerange="-320 320"/>
    <position name="act2" class="iiwa" joint="joint2" ctrlrange="-2.0944 2.0944" forcerange="-320 320"/>
    <position name="act3" class="iiwa" joint="joint3" ctrlrange="-2.96706 2.96706" forcerange="-176 176"/>
    <position name="act4" class="iiwa" joint="joint4" ctrlrange="-2.0944 2.0944" forcerange="-176 176"/>
    <position name="act5" class="iiwa" joint="joint5" ctrlrange="-2.96706 2.96706" forcerange="-110 110"/>
    <position name="act6" class="iiwa" joint="joint6" ctrlrange="-2.0944 2.0944" forcerange="-40 40"/>
    <position name="act7" class="iiwa" joint="joint7" ctrlrange="-3.05433 3.05433" forcerange="-40 40"/>
  </actuator>
</mujoco>
