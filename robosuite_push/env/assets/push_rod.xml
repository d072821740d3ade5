<mujoco model="push_rod">
    <!-- A rigid rod on the Panda's flange, like the pole that pushes the box in the video.
         The rod's axis is the gripper frame's z (pointing away from the flange). -->
    <worldbody>
        <body name="push_rod" pos="0 0 0">
            <site name="ft_frame" pos="0 0 0" size="0.01 0.01 0.01" rgba="1 0 0 1" type="sphere" group="1"/>
            <inertial pos="0 0 0.08" mass="0.2" diaginertia="5e-4 5e-4 2e-5"/>
            <geom name="mount_vis" type="cylinder" pos="0 0 0.01" size="0.03 0.01" contype="0" conaffinity="0" group="1" rgba="0.3 0.3 0.3 1" mass="0"/>
            <geom name="rod_collision" type="capsule" fromto="0 0 0.02 0 0 0.19" size="0.012" group="0" rgba="0.95 0.95 0.95 1" friction="0.3 0.005 0.0001" mass="0"/>
            <geom name="rod_vis" type="capsule" fromto="0 0 0.02 0 0 0.19" size="0.012" contype="0" conaffinity="0" group="1" rgba="0.95 0.95 0.95 1" mass="0"/>
            <body name="eef" pos="0 0 0.17" quat="0.707105 0 0 -0.707105">
                <site name="grip_site" pos="0 0 0" size="0.004" rgba="1 0 0 0.5" type="sphere" group="1"/>
                <site name="ee_x" pos="0.1 0 0" size="0.005 .1" quat="0.707105 0 0.707108 0" rgba="1 0 0 0" type="cylinder" group="1"/>
                <site name="ee_y" pos="0 0.1 0" size="0.005 .1" quat="0.707105 0.707108 0 0" rgba="0 1 0 0" type="cylinder" group="1"/>
                <site name="ee_z" pos="0 0 0.1" size="0.005 .1" quat="1 0 0 0" rgba="0 0 1 0" type="cylinder" group="1"/>
                <site name="grip_site_cylinder" pos="0 0 0" size="0.001 10" rgba="0 1 0 0" type="cylinder" group="1"/>
            </body>
        </body>
    </worldbody>
    <sensor>
        <force name="force_ee" site="ft_frame"/>
        <torque name="torque_ee" site="ft_frame"/>
    </sensor>
</mujoco>
