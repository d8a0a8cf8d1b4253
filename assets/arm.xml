<!-- A planar arm with three revolute joints about the vertical axis, link proportions after
     Baxter's shoulder (S1), elbow (E1) and wrist (W1) pitch joints as in Zhang et al. 2015.
     reach.sim.model.build_model sets each link's length from the task preset and removes
     links the preset does not use (reach-2dof). -->
<mujoco model="arm">
  <compiler angle="radian"/>
  <default>
    <joint type="hinge" axis="0 0 1" limited="true" damping="0"/>
    <geom contype="0" conaffinity="0" mass="0.1"/>
    <default class="link">
      <geom type="capsule" size="0.05" material="link"/>
    </default>
    <default class="marker">
      <geom type="sphere" size="0.06" material="joint"/>
    </default>
  </default>
  <asset>
    <material name="base" rgba="0.15 0.15 0.18 1" specular="0.1" shininess="0"/>
    <material name="link" rgba="0.10 0.35 0.85 1" specular="0.1" shininess="0"/>
    <material name="link2" rgba="0.10 0.65 0.30 1" specular="0.1" shininess="0"/>
    <material name="link3" rgba="0.95 0.75 0.10 1" specular="0.1" shininess="0"/>
    <material name="joint" rgba="0.12 0.12 0.12 1" specular="0.1" shininess="0"/>
  </asset>
  <worldbody>
    <body name="base" pos="0 0 0">
      <geom name="base" type="cylinder" size="0.1 0.02" pos="0 0 0.02" material="base"/>
      <body name="link1" pos="0 0 0.06">
        <joint name="joint1" range="-2.6 2.6"/>
        <geom name="joint1" class="marker"/>
        <geom name="link1" class="link" fromto="0 0 0 0.36 0 0"/>
        <body name="link2" pos="0.36 0 0">
          <joint name="joint2" range="-2.5 2.5"/>
          <geom name="joint2" class="marker"/>
          <geom name="link2" class="link" fromto="0 0 0 0.37 0 0" material="link2"/>
          <body name="link3" pos="0.37 0 0">
            <joint name="joint3" range="-2.5 2.5"/>
            <geom name="joint3" class="marker"/>
            <geom name="link3" class="link" fromto="0 0 0 0.23 0 0" material="link3"/>
            <geom name="fingertip" type="sphere" size="0.055" pos="0.23 0 0" material="link3"/>
            <site name="fingertip" pos="0.23 0 0" size="0.01"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
