<!-- The reaching scene: table, floor, lights, the fixed external camera, the target and
     hidden distractor slots. The arm (arm.xml) is attached at the frame "arm_mount" by
     reach.sim.model.build_model. Render settings are the fast ones (no shadows, no
     multisampling); domains that want costly effects switch them on explicitly.
     Everything a domain randomises is pre-allocated here (textures, three lights, four
     distractors) so that an episode's appearance is written into compiled model fields,
     never recompiled. -->
<mujoco model="reach_scene">
  <compiler angle="radian"/>
  <!-- The arm is position-controlled (joint increments are written to qpos), so no
       dynamics are integrated; the timestep only sets the control period reported. -->
  <option timestep="0.05" gravity="0 0 0"/>
  <visual>
    <global offwidth="64" offheight="64"/>
    <!-- Capsules and spheres a few pixels wide need no fine tessellation: 12 slices and 6
         stacks instead of 28 and 16 renders 2.3x faster on a software rasteriser. -->
    <quality shadowsize="0" offsamples="0" numslices="12" numstacks="6"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.45 0.45 0.45" specular="0 0 0"/>
    <map znear="0.05" zfar="20"/>
  </visual>
  <asset>
    <!-- 64x64 texture slots: domains draw procedural patterns into their pixels and bind
         them to the table or floor material. Plain colours stay untextured: texture
         sampling costs 1.5x render time on a software rasteriser. -->
    <texture name="table" type="2d" builtin="flat" width="64" height="64" rgb1="0.62 0.62 0.60"/>
    <texture name="floor" type="2d" builtin="flat" width="64" height="64" rgb1="0.25 0.27 0.30"/>
    <material name="table" rgba="0.62 0.62 0.60 1" specular="0" shininess="0" reflectance="0"/>
    <material name="floor" rgba="0.25 0.27 0.30 1" specular="0" shininess="0" reflectance="0"/>
    <material name="target" rgba="0.90 0.12 0.10 1" specular="0"/>
    <material name="distractor" rgba="0.5 0.5 0.5 1" specular="0"/>
  </asset>
  <worldbody>
    <light name="key" pos="0.4 -0.4 3.0" dir="-0.13 0.13 -1" diffuse="0.55 0.55 0.55"
           specular="0.1 0.1 0.1" castshadow="false"/>
    <light name="fill" pos="-1.2 0.8 2.4" dir="0.45 -0.3 -1" diffuse="0.3 0.3 0.3"
           specular="0 0 0" castshadow="false" active="false"/>
    <light name="rim" pos="1.2 1.2 2.0" dir="-0.5 -0.5 -1" diffuse="0.3 0.3 0.3"
           specular="0 0 0" castshadow="false" active="false"/>
    <!-- The floor is the background seen around the table's edges. -->
    <geom name="floor" type="plane" pos="0 0 -0.8" size="4 4 0.1" material="floor"
          contype="0" conaffinity="0"/>
    <geom name="table" type="box" pos="0 0 -0.02" size="1.02 1.02 0.02" material="table"
          contype="0" conaffinity="0"/>
    <!-- Looking straight down at the table; fovy 50 shows the reach disc (radius 0.96 m
         plus the target) and a band of background around the table. -->
    <camera name="fixed" pos="0 0 2.6" xyaxes="1 0 0 0 1 0" fovy="50"/>
    <frame name="arm_mount" pos="0 0 0"/>
    <body name="target" mocap="true" pos="0.5 0.5 0.004">
      <geom name="target" type="cylinder" size="0.07 0.004" material="target"
            contype="0" conaffinity="0"/>
    </body>
    <!-- Distractor slots: no collisions, low enough (top below the arm's links) never to
         hide the arm from the overhead camera; in geom group 5, which is not drawn, unless
         a domain shows them. -->
    <geom name="distractor0" type="box" pos="0 0 -5" size="0.05 0.05 0.02" material="distractor"
          group="5" contype="0" conaffinity="0"/>
    <geom name="distractor1" type="box" pos="0 0 -5" size="0.05 0.05 0.02" material="distractor"
          group="5" contype="0" conaffinity="0"/>
    <geom name="distractor2" type="box" pos="0 0 -5" size="0.05 0.05 0.02" material="distractor"
          group="5" contype="0" conaffinity="0"/>
    <geom name="distractor3" type="box" pos="0 0 -5" size="0.05 0.05 0.02" material="distractor"
          group="5" contype="0" conaffinity="0"/>
  </worldbody>
</mujoco>
