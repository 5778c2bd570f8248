<!--
  Benchmark tabletop: a table whose top is the plane z = 0, three RGB-D cameras and the gripper.
  Produce is inserted at run time (dfgrasp.sim.scene). Physics options follow the measured
  recipe in docs/physics_recipe.md; see the comments on each unusual number.
-->
<mujoco model="dfgrasp_tabletop">
  <include file="../gripper/gripper.xml"/>

  <!-- elliptic cone + impratio 10: a pinch holds at the Coulomb force (pyramidal cones and
       impratio 1 let produce creep through the pads at ~3 mm/s); noslip removes the last creep.
       implicitfast keeps the stiff finger damping and gantry servos stable at 2 ms. -->
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="10"
          noslip_iterations="3"/>

  <statistic center="0 0 0.05" extent="0.5"/>
  <visual>
    <headlight diffuse="0.4 0.4 0.4" ambient="0.35 0.35 0.35" specular="0 0 0"/>
    <global offwidth="1280" offheight="960"/>
    <quality shadowsize="2048"/>
    <!-- Depth is rendered between these planes (fractions of extent): 0.05 m to 12.5 m. -->
    <map znear="0.1" zfar="25"/>
  </visual>

  <asset>
    <texture type="2d" name="wood" builtin="flat" rgb1="0.62 0.5 0.38" rgb2="0.55 0.44 0.33"
             mark="random" random="0.25" markrgb="0.5 0.4 0.3" width="512" height="512"/>
    <material name="table" texture="wood" texrepeat="3 3" reflectance="0.02"/>
    <material name="floor" rgba="0.3 0.32 0.35 1"/>
  </asset>

  <worldbody>
    <light name="key" pos="0.4 -0.4 1.4" dir="-0.3 0.3 -1" diffuse="0.6 0.6 0.6" castshadow="true"/>
    <light name="fill" pos="-0.5 0.3 1.2" dir="0.4 -0.2 -1" diffuse="0.3 0.3 0.3" castshadow="false"/>
    <geom name="floor" type="plane" pos="0 0 -0.75" size="2 2 0.05" material="floor"
          contype="0" conaffinity="0"/>
    <!-- Table top at z = 0; friction 0.6 for wood against produce (priority 1 produce geoms
         set it for produce contacts anyway). -->
    <body name="table">
      <geom name="table_top" type="box" pos="0 0 -0.02" size="0.45 0.35 0.02" material="table"
            friction="0.6 0.005 0.0001"/>
    </body>
    <body name="workspace" pos="0 0 0.03"/>

    <!-- RGB-D cameras aimed at the workspace centre. fovy 42 deg is the vertical field of an
         Intel RealSense D435 colour stream (69 x 42 deg). primary: 0.55 m away, 55 deg down. -->
    <camera name="primary" mode="targetbody" target="workspace" fovy="42"
            pos="0.32 0 0.45"/>
    <camera name="left" mode="targetbody" target="workspace" fovy="42"
            pos="-0.16 0.28 0.45"/>
    <camera name="right" mode="targetbody" target="workspace" fovy="42"
            pos="-0.16 -0.28 0.45"/>
  </worldbody>
</mujoco>
