<mujoco model="suction_gripper">
    <!-- A vacuum cup on a short tool flange. The cup face is the eef frame; the cup geom is visual
         only: holding is an equality weld the Palletize task switches on (see suction.py). -->
    <worldbody>
        <body name="suction_gripper" pos="0 0 0" quat="0.707105 0 0 -0.707105">
            <site name="ft_frame" pos="0 0 0" size="0.01 0.01 0.01" rgba="1 0 0 1" type="sphere" group="1"/>
            <inertial pos="0 0 0.04" mass="0.5" diaginertia="1e-3 1e-3 1e-3"/>
            <geom name="flange" type="cylinder" size="0.04 0.02" pos="0 0 0.02" contype="0" conaffinity="0" group="1" rgba="0.2 0.2 0.2 1"/>
            <geom name="cup" type="cylinder" size="0.05 0.02" pos="0 0 0.06" contype="0" conaffinity="0" group="1" rgba="0.1 0.3 0.8 1"/>
            <body name="eef" pos="0 0 0.08" quat="1 0 0 0">
                <site name="grip_site" pos="0 0 0" size="0.01 0.01 0.01" rgba="1 0 0 0.5" type="sphere" group="1"/>
                <site name="ee_x" pos="0.1 0 0" size="0.005 .1" quat="0.707105 0 0.707108 0" rgba="1 0 0 0" type="cylinder" group="1"/>
                <site name="ee_y" pos="0 0.1 0" size="0.005 .1" quat="0.707105 0.707108 0 0" rgba="0 1 0 0" type="cylinder" group="1"/>
                <site name="ee_z" pos="0 0 0.1" size="0.005 .1" quat="1 0 0 0" rgba="0 0 1 0" type="cylinder" group="1"/>
                <site name="grip_site_cylinder" pos="0 0 0" size="0.005 10" rgba="0 1 0 0.3" type="cylinder" group="1"/>
            </body>
        </body>
    </worldbody>
    <sensor>
        <force name="force_ee" site="ft_frame"/>
        <torque name="torque_ee" site="ft_frame"/>
    </sensor>
</mujoco>
