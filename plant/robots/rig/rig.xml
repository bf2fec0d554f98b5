<!--
  Single-joint test rig of humanoid-hil (ARCHITECTURE.md §6): one COMAN-like series-elastic
  actuator driving a link about the hinge "joint".

  MuJoCo simulates the LINK side only. The motor, harmonic drive and series spring are integrated
  by the plant's actuator array (they are richer than MuJoCo's actuator models: inductance, back-EMF,
  current limit, smoothed Coulomb friction); the spring torque enters as qfrc_applied on "joint".

  The numbers below are the defaults of plant.config.RigConfig; plant.robots.rig loads this file and
  overwrites the link's mass, CoM distance and inertia, the joint damping, the timestep and the
  rig orientation (gravity on: hinge axis horizontal, the link hangs down at q = 0; gravity off:
  hinge axis vertical, the link swings in the horizontal plane) from RigConfig at load time.
  The file is valid MJCF on its own and simulates the default rig with its axis horizontal.
-->
<mujoco model="single_joint_rig">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.0005" integrator="Euler" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>

  <default>
    <geom contype="0" conaffinity="0" rgba="0.7 0.7 0.75 1"/>
  </default>

  <worldbody>
    <light pos="0 -1 1.5" dir="0 1 -1"/>
    <geom name="floor" type="plane" size="1 1 0.01" pos="0 0 -0.6" rgba="0.9 0.9 0.9 1"/>
    <!-- The rig's frame: hinge axis along its local y. plant.robots.rig turns it for gravity off. -->
    <body name="rig" pos="0 0 0">
      <geom name="housing" type="cylinder" size="0.04 0.03" quat="0.7071068 0.7071068 0 0"
            rgba="0.2 0.2 0.25 1"/>
      <body name="link" pos="0 0 0">
        <joint name="joint" type="hinge" axis="0 1 0" damping="0.01"/>
        <!-- mass m, CoM at distance l from the axis (along -z), inertia about the CoM. -->
        <inertial pos="0 0 -0.3" mass="1.0" diaginertia="0.01 0.01 0.01"/>
        <geom name="link_bar" type="capsule" fromto="0 0.045 0 0 0.045 -0.3" size="0.012"
              rgba="0.85 0.45 0.1 1"/>
        <geom name="load" type="sphere" pos="0 0.045 -0.3" size="0.03" rgba="0.85 0.45 0.1 1"/>
      </body>
    </body>
  </worldbody>
</mujoco>
