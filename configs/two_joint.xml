<!-- The paper's four limb mounts (SPEC section 4), each limb a two-link arm: a shoulder
     and an elbow hinge about +y (theta = 0 hanging down, +theta swinging back), links of
     0.42 m and 0.39 m (together the 0.81 m thumb-tip reach) and 4.7 kg and 3.76 kg (together
     10 % of 84.6 kg), each a solid cylinder of radius 3.5 cm with its real inertia.
     The trunk is the world; the massless harness at T10 carries the force/torque sensors
     that srl_jax's MJX backend reads (M = -torque). Used by configs/two_joint.yaml. -->
<mujoco model="srl_two_joint">
  <compiler angle="radian" autolimits="true"/>
  <visual><global offwidth="1920" offheight="1080"/></visual>
  <option gravity="0 0 -9.81" timestep="0.01">
    <flag contact="disable"/>
  </option>
  <worldbody>
    <light pos="0 -2 3" dir="0 1 -1.2"/>
    <geom name="trunk" type="box" pos="0.02 0 0" size="0.12 0.17 0.3" rgba="0.72 0.62 0.55 1" contype="0" conaffinity="0"/>
    <body name="harness" pos="0 0 0">
      <site name="t10" pos="0 0 0" size="0.02" rgba="0.1 0.3 1 1"/>
      <body name="limb1_upper" pos="-0.13 -0.2075 0.209">
        <joint name="limb1_shoulder" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 -0.21" mass="4.7" diaginertia="0.0705294 0.0705294 0.00287875"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.42" size="0.035" rgba="0.9 0.7 0.1 1" contype="0" conaffinity="0"/>
        <body name="limb1_fore" pos="0 0 -0.42">
          <joint name="limb1_elbow" type="hinge" axis="0 1 0"/>
          <inertial pos="0 0 -0.195" mass="3.76" diaginertia="0.0488095 0.0488095 0.002303"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.39" size="0.03" rgba="0.95 0.8 0.2 1" contype="0" conaffinity="0"/>
          <site name="limb1_tip" pos="0 0 -0.39" size="0.02" rgba="0.9 0.2 0.2 1"/>
        </body>
      </body>
      <body name="limb2_upper" pos="-0.13 0.2075 0.209">
        <joint name="limb2_shoulder" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 -0.21" mass="4.7" diaginertia="0.0705294 0.0705294 0.00287875"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.42" size="0.035" rgba="0.9 0.7 0.1 1" contype="0" conaffinity="0"/>
        <body name="limb2_fore" pos="0 0 -0.42">
          <joint name="limb2_elbow" type="hinge" axis="0 1 0"/>
          <inertial pos="0 0 -0.195" mass="3.76" diaginertia="0.0488095 0.0488095 0.002303"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.39" size="0.03" rgba="0.95 0.8 0.2 1" contype="0" conaffinity="0"/>
          <site name="limb2_tip" pos="0 0 -0.39" size="0.02" rgba="0.9 0.2 0.2 1"/>
        </body>
      </body>
      <body name="limb3_upper" pos="-0.13 -0.172 -0.169">
        <joint name="limb3_shoulder" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 -0.21" mass="4.7" diaginertia="0.0705294 0.0705294 0.00287875"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.42" size="0.035" rgba="0.9 0.7 0.1 1" contype="0" conaffinity="0"/>
        <body name="limb3_fore" pos="0 0 -0.42">
          <joint name="limb3_elbow" type="hinge" axis="0 1 0"/>
          <inertial pos="0 0 -0.195" mass="3.76" diaginertia="0.0488095 0.0488095 0.002303"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.39" size="0.03" rgba="0.95 0.8 0.2 1" contype="0" conaffinity="0"/>
          <site name="limb3_tip" pos="0 0 -0.39" size="0.02" rgba="0.9 0.2 0.2 1"/>
        </body>
      </body>
      <body name="limb4_upper" pos="-0.13 0.172 -0.169">
        <joint name="limb4_shoulder" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 -0.21" mass="4.7" diaginertia="0.0705294 0.0705294 0.00287875"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.42" size="0.035" rgba="0.9 0.7 0.1 1" contype="0" conaffinity="0"/>
        <body name="limb4_fore" pos="0 0 -0.42">
          <joint name="limb4_elbow" type="hinge" axis="0 1 0"/>
          <inertial pos="0 0 -0.195" mass="3.76" diaginertia="0.0488095 0.0488095 0.002303"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.39" size="0.03" rgba="0.95 0.8 0.2 1" contype="0" conaffinity="0"/>
          <site name="limb4_tip" pos="0 0 -0.39" size="0.02" rgba="0.9 0.2 0.2 1"/>
        </body>
      </body>
    </body>
  </worldbody>
  <sensor>
    <force name="t10_force" site="t10"/>
    <torque name="t10_torque" site="t10"/>
  </sensor>
</mujoco>
