# The single-joint test rig's COMAN-like series-elastic actuator and its sensors, as a robot's
# actuator file (plant.config.ActuatorsConfig: groups of plant.config.ActuatorParams
# and plant.config.SensorParams, each joint mapped to one). SI units; "output side" = after
# the harmonic drive.
#
# The actuator follows the COMAN joint design (Tsagarakis et al., "Compliant humanoid COMAN:
# optimal joint stiffness tuning for modal frequency control", ICRA 2013, and the paper's
# Fig. 1): a Kollmorgen RBE frameless brushless motor, a Harmonic Drive CSD unit of ratio
# 100:1 and a series elastic module before the link. Where a value is "typical" it is of the
# order found on data sheets of that motor/gear class, not the data sheet of one part number;
# "chosen" means picked for the emulator. The defaults in plant/config.py are these numbers
# (tests/plant/test_plant_config_yaml.py checks that the two agree).

groups:
  rig:
    actuator:
      gear_ratio: 100.0                 # HD CSD harmonic drive 100:1, as in COMAN's joints
      torque_constant_nm_a: 0.04        # typical of a small RBE frameless winding (0.03-0.05 N·m/A); chosen 0.04
      back_emf_v_s_rad: 0.04            # = k_t in SI units (ideal motor, V·s/rad = N·m/A); the paper also takes k_e = k_t
      resistance_ohm: 2.0               # typical phase-to-phase resistance of such a winding (1-3 Ω); chosen 2.0
      inductance_h: 0.0005              # typical winding inductance (0.3-1 mH); gives L/R = 0.25 ms
      rotor_inertia_kg_m2: 8.0e-6       # RBE rotor plus CSD wave generator, typical order 5-10e-6; J_m N² = 0.08 kg m² at the output
      coulomb_friction_nm: 0.8          # chosen: order 1 N·m at the output; the paper: friction "is considerable in Coman due to high gear ratios"
      viscous_friction_nm_s_rad: 0.5    # chosen: viscous friction at the output (0.5 N·m at 1 rad/s), small beside the 8 N·m·s/rad of back-EMF damping
      stribeck_extra_nm: 0.0            # chosen: off; the paper found stiction/Stribeck terms brought no improvement
      stribeck_velocity_rad_s: 0.02     # chosen: Stribeck velocity, used only when stribeck_extra_nm > 0
      friction_smoothing_rad_s: 1.0e-6  # chosen: numerical tanh width of sign(θ̇), far below one motor-encoder count per tick (3.8e-3 rad/s)
      spring_stiffness_nm_rad: 200.0    # COMAN series elastic modules: a few hundred N·m/rad (Tsagarakis et al. 2013); chosen at the low end
      spring_damping_nm_s_rad: 0.5      # chosen: light structural damping of the spring module
      supply_voltage_v: 24.0            # chosen: motor bus voltage of the emulated drivers
      current_limit_a: 8.0              # chosen: driver current limit, gives 32 N·m at the output
      torque_limit_nm: 30.0             # chosen: joint torque limit for boards and WBC, just under the current-limited 32 N·m

    sensors:
      motor_encoder_counts_per_rev: 16384   # chosen: 14-bit motor-side encoder; 2π/(16384·100) = 3.8 µrad at the output
      link_encoder_counts_per_rev: 4096     # typical 12-bit absolute magnetic encoder after the spring (1.5 mrad): the paper's "low resolution"
      torque_resolution_nm: 0.02            # chosen: torque-sensor ADC step
      torque_noise_std_nm: 0.02             # chosen: torque-sensor noise, one standard deviation
      current_resolution_a: 0.001           # chosen: current-sense ADC step (1 mA)
      current_noise_std_a: 0.005            # chosen: current-sense noise, one standard deviation (5 mA)

joints:
  joint: rig                         # the rig's one joint (configs/robots/rig/buses.yaml)
