<!--
  A parallel two-finger gripper after the Robotiq 2F-85, written for openad-gym: 0-85 mm opening
  between the pads, two prismatic fingers (each 0-42.5 mm) kept symmetric by a joint equality, one
  position actuator on the left finger (gear 2, so its control is the pad-to-pad opening in
  metres; the right finger follows through the equality), and high-friction pads with torsional friction (condim 4).

  Frame: z points out of the flange (approach direction), the fingers close along y. The tool-centre
  site "tcp" lies between the pad centres, 0.145 m from the mounting face. Mass about 0.9 kg.
-->
<mujoco model="gripper">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="gripper">
      <geom contype="2" conaffinity="1" rgba="0.15 0.15 0.15 1" friction="0.6"/>
      <joint type="slide" range="0 0.0425" armature="0.01" damping="300"/>
      <default class="pad">
        <geom type="box" size="0.011 0.003 0.0175" friction="1.0 0.01 0.0001" condim="4"
              solref="0.004 1" solimp="0.95 0.99 0.001" rgba="0.55 0.55 0.55 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="gripper_base" childclass="gripper" gravcomp="1">
      <geom name="coupling" type="cylinder" size="0.0375 0.03" pos="0 0 0.03" mass="0.35"/>
      <geom name="palm" type="box" size="0.022 0.055 0.0175" pos="0 0 0.0775" mass="0.35"/>
      <site name="tcp" pos="0 0 0.145" size="0.006" rgba="0 1 0 1" group="4"/>
      <body name="left_finger" pos="0 0 0" gravcomp="1">
        <joint name="left_finger_joint" axis="0 1 0"/>
        <geom name="left_finger_link" type="box" size="0.011 0.006 0.0325" pos="0 0.012 0.1275" mass="0.08"/>
        <geom name="left_pad" class="pad" pos="0 0.003 0.145" mass="0.01"/>
      </body>
      <body name="right_finger" pos="0 0 0" gravcomp="1">
        <joint name="right_finger_joint" axis="0 -1 0"/>
        <geom name="right_finger_link" type="box" size="0.011 0.006 0.0325" pos="0 -0.012 0.1275" mass="0.08"/>
        <geom name="right_pad" class="pad" pos="0 -0.003 0.145" mass="0.01"/>
      </body>
    </body>
  </worldbody>

  <equality>
    <joint name="finger_coupling" joint1="left_finger_joint" joint2="right_finger_joint" polycoef="0 1 0 0 0"
           solref="0.005 1"/>
  </equality>

  <actuator>
    <position name="gripper" joint="left_finger_joint" gear="2" ctrlrange="0 0.085" kp="3000" forcelimited="true"
              forcerange="-60 60"/>
  </actuator>
</mujoco>
