<!--
  dfgrasp force-controlled parallel gripper.

  A palm on a Cartesian gantry (x, y, z slides and a yaw hinge, position-controlled) carries two
  fingers on independent slide joints. Each finger is driven by a `motor` actuator with gear 1,
  so its control is the finger's squeeze force in newtons: with the object between the pads the
  normal force on each pad equals the command (the quantity the paper's force laws predict).
  Derivations of the numbers are in README.md.
-->
<mujoco model="dfgrasp_gripper">
  <compiler angle="radian" autolimits="true" inertiafromgeom="auto"/>

  <default>
    <default class="gripper">
      <joint damping="0" armature="0"/>
      <geom rgba="0.35 0.37 0.40 1"/>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2" density="0"/>
      </default>
      <default class="collision">
        <geom group="3"/>
      </default>
      <!-- Soft silicone pad. condim 4 adds torsional friction: at condim 3 a pinched strawberry
           rotates about the pinch axis and needs 3.5x the Coulomb force. solref/solimp give a
           stiff but smooth contact (docs/physics_recipe.md). priority 0: the produce geom has
           priority 1, so the catalog's produce-pad friction governs the contact. -->
      <default class="pad">
        <geom type="box" group="3" condim="4" priority="0" friction="1 0.005 0.0001"
              solref="0.005 1" solimp="0.95 0.99 0.001" rgba="0.15 0.15 0.15 1"/>
      </default>
      <default class="finger_slide">
        <!-- 5 N*s/m: with the closing force of a guarded close this caps finger speed at F/5 m/s,
             so contact arrives slowly and the ramp does not overshoot. -->
        <joint type="slide" damping="5" armature="0.001" range="0 0.1" limited="true"/>
      </default>
    </default>
  </default>

  <asset>
    <!-- Pad face: 24 x 24 mm, 5 mm thick at its centre, its front (-y) curved about the
         vertical axis with a 40 mm radius (1.8 mm sagitta). A flat box face meets a cylinder
         lying across the pads along a line, and MuJoCo's multi-point contact then puts the
         load at one end of that line: the item pitches and needs 2.5x the Coulomb force. Curved
         in x and straight in z, the pad meets round and cylindrical produce in a point at its
         horizontal centre and at the item's widest section. -->
    <mesh name="pad_face" vertex="-0.01200 -0.00066 -0.01200 -0.01200 -0.00066 0.01200 -0.00900 -0.00147 -0.01200 -0.00900 -0.00147 0.01200 -0.00600 -0.00205 -0.01200 -0.00600 -0.00205 0.01200 -0.00300 -0.00239 -0.01200 -0.00300 -0.00239 0.01200 0.00000 -0.00250 -0.01200 0.00000 -0.00250 0.01200 0.00300 -0.00239 -0.01200 0.00300 -0.00239 0.01200 0.00600 -0.00205 -0.01200 0.00600 -0.00205 0.01200 0.00900 -0.00147 -0.01200 0.00900 -0.00147 0.01200 0.01200 -0.00066 -0.01200 0.01200 -0.00066 0.01200 -0.01200 0.00250 -0.01200 -0.01200 0.00250 0.01200 0.01200 0.00250 -0.01200 0.01200 0.00250 0.01200"/>
  </asset>

  <worldbody>
    <!-- The gantry base; the palm parks at z = 0.35 m, x = -0.30 m, out of the cameras' views. -->
    <body name="palm" childclass="gripper" pos="0 0 0" gravcomp="1">
      <joint name="palm_x" type="slide" axis="1 0 0" range="-0.6 0.6" damping="80"/>
      <joint name="palm_y" type="slide" axis="0 1 0" range="-0.6 0.6" damping="80"/>
      <joint name="palm_z" type="slide" axis="0 0 1" range="0 0.7" damping="80"/>
      <joint name="palm_yaw" type="hinge" axis="0 0 1" range="-3.2 3.2" damping="2"/>
      <!-- The palm frame: origin at the grasp centre between the pad faces, x across the
           fingers' width, y along finger travel (the pinch axis), z up. The palm block sits
           above the fingers (0.13 m over the pad centre), and the pad reaches 12 mm below it. -->
      <geom name="palm_block" class="collision" type="box" size="0.03 0.117 0.015" pos="0 0 0.145"
            mass="0.4"/>
      <geom class="visual" type="box" size="0.03 0.117 0.015" pos="0 0 0.145"/>
      <site name="grasp_centre" pos="0 0 0" size="0.003" rgba="1 0 0 0.5" group="4"/>

      <!-- Left finger at +y closes towards -y; the joint value is its travel from fully open. -->
      <body name="left_finger" pos="0 0.1025 0" gravcomp="1">
        <joint name="left_slide" class="finger_slide" axis="0 -1 0"/>
        <geom name="left_link" class="collision" type="box" size="0.012 0.006 0.065"
              pos="0 0.0085 0.063" mass="0.03"/>
        <geom class="visual" type="box" size="0.012 0.006 0.065" pos="0 0.0085 0.063"/>
        <!-- 24 x 24 mm pad face, 5 mm thick; its inner face is 2.5 mm in front of the link. -->
        <geom name="left_pad" class="pad" type="mesh" mesh="pad_face" mass="0.005"/>
        <site name="left_pad_site" type="box" size="0.0125 0.0045 0.0125" pos="0 0 0"
              rgba="0 1 0 0.3" group="4"/>
      </body>
      <body name="right_finger" pos="0 -0.1025 0" gravcomp="1">
        <joint name="right_slide" class="finger_slide" axis="0 1 0"/>
        <geom name="right_link" class="collision" type="box" size="0.012 0.006 0.065"
              pos="0 -0.0085 0.063" mass="0.03"/>
        <geom class="visual" type="box" size="0.012 0.006 0.065" pos="0 -0.0085 0.063"/>
        <geom name="right_pad" class="pad" type="mesh" mesh="pad_face" quat="0 0 0 1"
              mass="0.005"/>
        <site name="right_pad_site" type="box" size="0.0125 0.0045 0.0125" pos="0 0 0"
              rgba="0 1 0 0.3" group="4"/>
      </body>
    </body>
  </worldbody>

  <contact>
    <exclude body1="palm" body2="left_finger"/>
    <exclude body1="palm" body2="right_finger"/>
    <exclude body1="left_finger" body2="right_finger"/>
  </contact>

  <actuator>
    <!-- Gantry: stiff position servos (kp 20000 N/m sags 11 mm under a 2.3 kg napa cabbage
         with critical damping supplied by the joints' damping plus kv). -->
    <position name="palm_x" joint="palm_x" kp="20000" kv="400" ctrlrange="-0.6 0.6"/>
    <position name="palm_y" joint="palm_y" kp="20000" kv="400" ctrlrange="-0.6 0.6"/>
    <position name="palm_z" joint="palm_z" kp="20000" kv="400" ctrlrange="0 0.7"/>
    <position name="palm_yaw" joint="palm_yaw" kp="200" kv="8" ctrlrange="-3.2 3.2"/>
    <!-- Finger force in newtons; negative opens. 100 N is above every catalog crush force. -->
    <motor name="left_force" joint="left_slide" gear="1" ctrlrange="-20 100"/>
    <motor name="right_force" joint="right_slide" gear="1" ctrlrange="-20 100"/>
  </actuator>

  <sensor>
    <!-- touch = summed normal force of the contacts inside the site volume, i.e. the pad force. -->
    <touch name="left_touch" site="left_pad_site"/>
    <touch name="right_touch" site="right_pad_site"/>
    <jointpos name="left_travel" joint="left_slide"/>
    <jointpos name="right_travel" joint="right_slide"/>
  </sensor>
</mujoco>
