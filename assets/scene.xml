<!-- The reaching scene: table, floor, lights, the fixed external camera and the target.
     The arm (arm.xml) is attached at the frame "arm_mount" by reach.sim.model.build_model.
     Render settings are the fast ones (no shadows, no multisampling); domains that want
     costly effects switch them on explicitly. -->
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
    <material name="table" rgba="0.62 0.62 0.60 1" specular="0" shininess="0" reflectance="0"/>
    <material name="floor" rgba="0.25 0.27 0.30 1" specular="0" shininess="0" reflectance="0"/>
    <material name="target" rgba="0.90 0.12 0.10 1" specular="0"/>
  </asset>
  <worldbody>
    <light name="key" pos="0.4 -0.4 3.0" dir="-0.13 0.13 -1" diffuse="0.55 0.55 0.55"
           specular="0.1 0.1 0.1" castshadow="false"/>
    <geom name="floor" type="plane" pos="0 0 -0.8" size="4 4 0.1" material="floor"
          contype="0" conaffinity="0"/>
    <geom name="table" type="box" pos="0 0 -0.02" size="1.2 1.2 0.02" material="table"
          contype="0" conaffinity="0"/>
    <!-- Looking straight down at the table; fovy chosen so the whole reach disc
         (radius 0.96 m plus the target) is in view with a margin. -->
    <camera name="fixed" pos="0 0 2.6" xyaxes="1 0 0 0 1 0" fovy="46"/>
    <frame name="arm_mount" pos="0 0 0"/>
    <body name="target" mocap="true" pos="0.5 0.5 0.004">
      <geom name="target" type="cylinder" size="0.07 0.004" material="target"
            contype="0" conaffinity="0"/>
    </body>
  </worldbody>
</mujoco>
