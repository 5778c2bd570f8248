<!-- Stand-alone scene for inspecting the gripper (menagerie style): floor, light, gripper. -->
<mujoco model="dfgrasp_gripper_scene">
  <include file="gripper.xml"/>
  <statistic center="0 0 0.1" extent="0.4"/>
  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
  </visual>
  <asset>
    <texture type="2d" name="grid" builtin="checker" rgb1="0.25 0.3 0.35" rgb2="0.2 0.25 0.3"
             width="300" height="300"/>
    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0.1"/>
  </asset>
  <worldbody>
    <light pos="0 0 1.5" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="grid"/>
  </worldbody>
  <keyframe>
    <key name="open" qpos="0 0 0.2 0 0 0" ctrl="0 0 0.2 0 -1 -1"/>
  </keyframe>
</mujoco>
