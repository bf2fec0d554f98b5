# Per-joint actuators of the whole-body COMAN plant (plant.config.ActuatorsConfig):
# groups of parameters, every actuated joint mapped to a group, optional per-joint overrides.
# SI units; "output side" = after the harmonic drive. hil.config reads this file; the plant
# only validates the data (PlantConfig.model_validate({"actuators": <this>, ...})).
#
# Provenance. Every group starts from configs/robots/rig/actuators.yaml (the single-joint rig, whose
# values are documented there: Kollmorgen RBE frameless motor class, HD CSD 100:1, series
# elastic module; "typical" = order of data sheets of that class, "chosen" = picked for the
# emulator). A key not given in a group takes that single-joint value (the defaults of
# plant.config.ActuatorParams / SensorParams are those numbers). What differs per group is
# listed and said where it comes from.
#
# Effort and velocity limits: configs/robots/coman/parameters.yaml does NOT carry them (its
# source URDF has placeholders there, omitted on purpose), so they are chosen here: torque
# limits just under the current-limited motor torque k_t N I_limit, velocity limits just under
# the no-load speed V_supply / (k_e N) = 24 / 4 = 6 rad/s.
#
# Springs (COMAN's series elastic joints, a few hundred N·m/rad, Tsagarakis et al. ICRA 2013;
# the exact per-joint numbers are not in our references, so they are chosen). Stability of
# the explicit spring coupling at physics 2 kHz (dt = 0.5 ms), with the rotor J_m N² = 0.08
# kg m² and the smallest effective link inertia 1/(M⁻¹)_jj of the standing pose (MuJoCo mass
# matrix of plant/robots/coman/coman.xml; the plant checks ω dt <= 1 at reset, per joint and for the
# coupled system, and refuses a config naming the joint):
#   shoulder yaw 1.15e-3 kg m² (the lightest: upper arm about its long axis), elbow 3.1e-3,
#   ankles 2.0e-3, hip yaw 5.5e-3, knee 1.4e-2, hips/waist 1.9e-2 .. 4.3e-2.
#   ω = sqrt(k (1/J_rotor + 1/I_eff)): at k = 400, ω dt = 0.30 (shoulder yaw), 0.23 (ankles),
#   0.18 (elbow), <= 0.14 elsewhere; at k = 200 (arms) 0.21 for the shoulder yaw.
#   Unstable (ω dt > 1) would need k > ~4500 N·m/rad on the shoulder yaw, ~9000 on the ankles.
#   A rigid option is not offered: every group is a real series spring, stiff enough for the
#   gravity deflection to stay small (knee ~10 N·m / 400 = 0.025 rad) and soft enough for 2 kHz.

groups:
  leg:                  # hip sagittal/lateral/yaw and knee: the big joints carrying the robot
    actuator:
      current_limit_a: 12.0          # chosen: a leg drive sized above the arm's; 48 N·m at the output
      torque_limit_nm: 45.0          # chosen: just under the current-limited 48 N·m
      spring_stiffness_nm_rad: 400.0 # chosen within COMAN's few hundred N·m/rad; ω dt <= 0.14 here
      spring_damping_nm_s_rad: 0.5   # single-joint value (light structural damping)
    velocity_limit_rad_s: 5.5        # chosen: under the 6 rad/s no-load speed
  ankle:                # ankle pitch and roll: the foot is light (ω dt 0.23 at 400 N·m/rad)
    actuator:
      current_limit_a: 12.0          # chosen: as the legs (the ankles carry the whole robot)
      torque_limit_nm: 45.0          # chosen: just under 48 N·m
      spring_stiffness_nm_rad: 400.0 # chosen: as the legs; stable against the 2e-3 kg m² foot
      spring_damping_nm_s_rad: 0.5   # single-joint value
    velocity_limit_rad_s: 5.5        # chosen
  waist:                # waist sagittal/lateral/yaw: carries the torso and arms (~11 kg)
    actuator:
      current_limit_a: 10.0          # chosen: 40 N·m
      torque_limit_nm: 38.0          # chosen: just under 40 N·m
      spring_stiffness_nm_rad: 400.0 # chosen; ω dt <= 0.08 (heavy distal part)
      spring_damping_nm_s_rad: 0.5   # single-joint value
    velocity_limit_rad_s: 5.5        # chosen
  arm:                  # shoulder sagittal/lateral/yaw and elbow: light links, smaller loads
    actuator:
      current_limit_a: 8.0           # single-joint value: 32 N·m
      torque_limit_nm: 30.0          # single-joint value
      spring_stiffness_nm_rad: 200.0 # single-joint value (low end of COMAN's); ω dt 0.21 at the shoulder yaw
      spring_damping_nm_s_rad: 0.5   # single-joint value
    velocity_limit_rad_s: 5.5        # chosen

joints:
  WaistSag: waist
  WaistLat: waist
  WaistYaw: waist
  RShSag: arm
  RShLat: arm
  RShYaw: arm
  RElbj: arm
  LShSag: arm
  LShLat: arm
  LShYaw: arm
  LElbj: arm
  RHipSag: leg
  RHipLat: leg
  RHipYaw: leg
  RKneeSag: leg
  RAnkLat: ankle
  RAnkSag: ankle
  LHipSag: leg
  LHipLat: leg
  LHipYaw: leg
  LKneeSag: leg
  LAnkLat: ankle
  LAnkSag: ankle

overrides: {}           # e.g. RKneeSag: {spring_stiffness_nm_rad: 500.0}
