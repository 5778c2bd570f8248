<!--
  Clutter: the tabletop with static kitchen props; the episode adds the target (item 1) and
  distractor produce around it (dfgrasp.sim.scene.SCENES["clutter"]).
-->
<mujoco model="dfgrasp_clutter">
  <include file="tabletop.xml"/>
  <asset>
    <material name="ceramic" rgba="0.92 0.92 0.88 1" specular="0.4"/>
    <material name="board" rgba="0.78 0.66 0.48 1"/>
  </asset>
  <worldbody>
    <!-- Props sit outside the 0.2 m ring where produce is placed, but inside the views. -->
    <body name="mug" pos="-0.2 0.17 0">
      <geom name="mug" type="cylinder" size="0.04 0.05" pos="0 0 0.05" material="ceramic"/>
    </body>
    <body name="board" pos="0.2 -0.2 0">
      <geom name="board" type="box" size="0.11 0.07 0.008" pos="0 0 0.008" material="board"/>
    </body>
  </worldbody>
</mujoco>
