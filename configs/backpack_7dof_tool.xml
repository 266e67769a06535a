<!-- A two-arm backpack SRL: two 7-joint Kinova Gen3 arms (no gripper) on a backpack frame,
     one at each shoulder, hanging down at zero joint angles.

     Every arm number is Kinova's published model of the Gen3 7-DoF arm,
     GEN3_URDF_V12.urdf of ros_kortex (github.com/Kinovarobotics/ros_kortex,
     kortex_description/arms/gen3/7dof/urdf/, BSD-3-Clause), link by link:
     * link masses, COM positions and inertia tensors (the URDF's <inertial>; the 8 links of
       an arm weigh 8.49 kg);
     * link lengths: the joint origins (the URDF's <joint><origin>, its rpy rounded to
       4 digits as printed there, residuals below 1e-15 dropped);
     * joint ranges: Actuator2 +-2.41 rad, Actuator4 +-2.66, Actuator6 +-2.23; Actuators
       1, 3, 5, 7 turn without limit (the URDF's "continuous");
     * actuator torque limits: 39 N m for Actuators 1-4, 9 N m for 5-7 (the URDF's
       effort, here actuatorfrcrange).
     Not from Kinova (assumptions of this example): the backpack frame (2.0 kg, a box
     inertia), the mounts at the wearer's shoulders (0.13 m behind T10, +-0.2075 m: the
     paper's upper mounts, SPEC section 4; 1.439 m high, the 50th-percentile man's
     acromial height), the arm bases turned to hang down (euler 3.14159 0 0), and the
     capsule geoms (massless, for pictures).
     The world is the floor under the wearer; T10 is 0.13 m in front of and 0.209 m below
     the backpack frame's origin (configs/backpack_7dof.yaml, model.t10_m). srl_jax adds the
     T10 site and its sensors itself: this file is as a user would have it. -->
<!-- configs/backpack_7dof.xml (every number there and where it comes from) with one body
     added: a 3 kg tool on the right arm's flange ("right_tool", within the Gen3's 4 kg
     mid-range payload), so that the right arm's actuator limits bind
     (configs/backpack_7dof_tool.yaml). Nothing else differs: tests/test_models.py checks it. -->
<mujoco model="backpack_7dof_tool">
  <compiler angle="radian" eulerseq="XYZ" autolimits="true"/>
  <option gravity="0 0 -9.81" timestep="0.002"/>
  <default>
    <default class="link">
      <geom type="capsule" contype="0" conaffinity="0" rgba="0.75 0.75 0.75 1" mass="0"/>
    </default>
  </default>
  <worldbody>
    <light pos="0 -2 3" dir="0 1 -1.2"/>
    <geom name="floor" type="plane" size="2 2 0.1" rgba="0.85 0.85 0.85 1"/>
    <body name="backpack" pos="-0.13 0 1.439">
      <inertial pos="0 0 -0.2" mass="2.0" diaginertia="0.05 0.04 0.02"/>
      <geom type="box" pos="0 0 -0.2" size="0.03 0.2 0.25" rgba="0.3 0.3 0.35 1" contype="0" conaffinity="0" mass="0"/>
      <body name="left_base_link" pos="0 0.2075 0" euler="3.14159 0 0">
        <inertial pos="-0.000648 -0.000166 0.084487" mass="1.697" fullinertia="0.004622 0.004495 0.002079 9e-06 6e-05 9e-06"/>
        <geom class="link" fromto="0 0 0 0 0 0.156" size="0.045"/>
        <body name="left_Shoulder_Link" pos="0 0 0.15643" euler="3.1416 0 0">
          <joint name="left_Actuator1" axis="0 0 1" actuatorfrcrange="-39 39"/>
          <inertial pos="-2.3e-05 -0.010364 -0.07336" mass="1.3773" fullinertia="0.00457 0.004831 0.001409 1e-06 2e-06 0.000448"/>
          <geom class="link" fromto="0 0 0 -2.3e-05 -0.010364 -0.07336" size="0.04"/>
          <body name="left_HalfArm1_Link" pos="0 0.005375 -0.12838" euler="1.5708 0 0">
            <joint name="left_Actuator2" axis="0 0 1" range="-2.41 2.41" actuatorfrcrange="-39 39"/>
            <inertial pos="-4.4e-05 -0.09958 -0.013278" mass="1.1636" fullinertia="0.011088 0.001072 0.011255 5e-06 0 -0.000691"/>
            <geom class="link" fromto="0 0 0 -4.4e-05 -0.09958 -0.013278" size="0.04"/>
            <body name="left_HalfArm2_Link" pos="0 -0.21038 -0.006375" euler="-1.5708 0 0">
              <joint name="left_Actuator3" axis="0 0 1" actuatorfrcrange="-39 39"/>
              <inertial pos="-4.4e-05 -0.006641 -0.117892" mass="1.1636" fullinertia="0.010932 0.011127 0.001043 0 -7e-06 0.000606"/>
              <geom class="link" fromto="0 0 0 -4.4e-05 -0.006641 -0.117892" size="0.04"/>
              <body name="left_ForeArm_Link" pos="0 0.006375 -0.21038" euler="1.5708 0 0">
                <joint name="left_Actuator4" axis="0 0 1" range="-2.66 2.66" actuatorfrcrange="-39 39"/>
                <inertial pos="-1.8e-05 -0.075478 -0.015006" mass="0.9302" fullinertia="0.008147 0.000631 0.008316 -1e-06 0 -0.0005"/>
                <geom class="link" fromto="0 0 0 -1.8e-05 -0.075478 -0.015006" size="0.04"/>
                <body name="left_SphericalWrist1_Link" pos="0 -0.20843 -0.006375" euler="-1.5708 0 0">
                  <joint name="left_Actuator5" axis="0 0 1" actuatorfrcrange="-9 9"/>
                  <inertial pos="1e-06 -0.009432 -0.063883" mass="0.6781" fullinertia="0.001596 0.001607 0.000399 0 0 0.000256"/>
                  <geom class="link" fromto="0 0 0 1e-06 -0.009432 -0.063883" size="0.04"/>
                  <body name="left_SphericalWrist2_Link" pos="0 0.00017505 -0.10593" euler="1.5708 0 0">
                    <joint name="left_Actuator6" axis="0 0 1" range="-2.23 2.23" actuatorfrcrange="-9 9"/>
                    <inertial pos="1e-06 -0.045483 -0.00965" mass="0.6781" fullinertia="0.001641 0.00041 0.001641 0 0 -0.000278"/>
                    <geom class="link" fromto="0 0 0 1e-06 -0.045483 -0.00965" size="0.04"/>
                    <body name="left_Bracelet_Link" pos="0 -0.10593 -0.00017505" euler="-1.5708 0 0">
                      <joint name="left_Actuator7" axis="0 0 1" actuatorfrcrange="-9 9"/>
                      <inertial pos="-0.000281 -0.011402 -0.029798" mass="0.5006" fullinertia="0.000587 0.000369 0.000609 3e-06 3e-06 0.000118"/>
                      <geom class="link" fromto="0 0 0 -0.000281 -0.011402 -0.029798" size="0.04"/>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
      <body name="right_base_link" pos="0 -0.2075 0" euler="3.14159 0 0">
        <inertial pos="-0.000648 -0.000166 0.084487" mass="1.697" fullinertia="0.004622 0.004495 0.002079 9e-06 6e-05 9e-06"/>
        <geom class="link" fromto="0 0 0 0 0 0.156" size="0.045"/>
        <body name="right_Shoulder_Link" pos="0 0 0.15643" euler="3.1416 0 0">
          <joint name="right_Actuator1" axis="0 0 1" actuatorfrcrange="-39 39"/>
          <inertial pos="-2.3e-05 -0.010364 -0.07336" mass="1.3773" fullinertia="0.00457 0.004831 0.001409 1e-06 2e-06 0.000448"/>
          <geom class="link" fromto="0 0 0 -2.3e-05 -0.010364 -0.07336" size="0.04"/>
          <body name="right_HalfArm1_Link" pos="0 0.005375 -0.12838" euler="1.5708 0 0">
            <joint name="right_Actuator2" axis="0 0 1" range="-2.41 2.41" actuatorfrcrange="-39 39"/>
            <inertial pos="-4.4e-05 -0.09958 -0.013278" mass="1.1636" fullinertia="0.011088 0.001072 0.011255 5e-06 0 -0.000691"/>
            <geom class="link" fromto="0 0 0 -4.4e-05 -0.09958 -0.013278" size="0.04"/>
            <body name="right_HalfArm2_Link" pos="0 -0.21038 -0.006375" euler="-1.5708 0 0">
              <joint name="right_Actuator3" axis="0 0 1" actuatorfrcrange="-39 39"/>
              <inertial pos="-4.4e-05 -0.006641 -0.117892" mass="1.1636" fullinertia="0.010932 0.011127 0.001043 0 -7e-06 0.000606"/>
              <geom class="link" fromto="0 0 0 -4.4e-05 -0.006641 -0.117892" size="0.04"/>
              <body name="right_ForeArm_Link" pos="0 0.006375 -0.21038" euler="1.5708 0 0">
                <joint name="right_Actuator4" axis="0 0 1" range="-2.66 2.66" actuatorfrcrange="-39 39"/>
                <inertial pos="-1.8e-05 -0.075478 -0.015006" mass="0.9302" fullinertia="0.008147 0.000631 0.008316 -1e-06 0 -0.0005"/>
                <geom class="link" fromto="0 0 0 -1.8e-05 -0.075478 -0.015006" size="0.04"/>
                <body name="right_SphericalWrist1_Link" pos="0 -0.20843 -0.006375" euler="-1.5708 0 0">
                  <joint name="right_Actuator5" axis="0 0 1" actuatorfrcrange="-9 9"/>
                  <inertial pos="1e-06 -0.009432 -0.063883" mass="0.6781" fullinertia="0.001596 0.001607 0.000399 0 0 0.000256"/>
                  <geom class="link" fromto="0 0 0 1e-06 -0.009432 -0.063883" size="0.04"/>
                  <body name="right_SphericalWrist2_Link" pos="0 0.00017505 -0.10593" euler="1.5708 0 0">
                    <joint name="right_Actuator6" axis="0 0 1" range="-2.23 2.23" actuatorfrcrange="-9 9"/>
                    <inertial pos="1e-06 -0.045483 -0.00965" mass="0.6781" fullinertia="0.001641 0.00041 0.001641 0 0 -0.000278"/>
                    <geom class="link" fromto="0 0 0 1e-06 -0.045483 -0.00965" size="0.04"/>
                    <body name="right_Bracelet_Link" pos="0 -0.10593 -0.00017505" euler="-1.5708 0 0">
                      <joint name="right_Actuator7" axis="0 0 1" actuatorfrcrange="-9 9"/>
                      <inertial pos="-0.000281 -0.011402 -0.029798" mass="0.5006" fullinertia="0.000587 0.000369 0.000609 3e-06 3e-06 0.000118"/>
                      <geom class="link" fromto="0 0 0 -0.000281 -0.011402 -0.029798" size="0.04"/>
                      <!-- The payload: a 3 kg tool on the flange (0.0615 m past the bracelet,
                           Kinova's end_effector_link), its centre 0.05 m further out. -->
                      <body name="right_tool" pos="0 0 -0.1115">
                        <inertial pos="0 0 0" mass="3.0" diaginertia="0.003 0.003 0.003"/>
                        <geom class="link" type="sphere" size="0.05"/>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
