# What every whole-body scenario shares (each scenario file `extends` this one and overrides).
#
# The robot: COMAN from plant/robots/coman/coman.xml, 23 joints on five CAN FD buses
# (configs/robots/coman/buses.yaml), per-joint actuators (configs/robots/coman/actuators.yaml).
# Boards run the on-board torque loop, FF+P (paper eq. 2-4); the PC runs both estimators
# (staged in the loop, kinematic in the shadow) and the QP inverse dynamics (eq. 13) with the
# paper's weights. Sensor noise and IMU yaw drift are on (the actuator file's sensor groups and
# plant.imu below).
robot: coman
seed: 1
duration_s: 10.0
rates: {physics_hz: 2000, control_hz: 1000}
files:
  mjcf: ../../plant/robots/coman/coman.xml
  buses: ../robots/coman/buses.yaml
  actuators: ../robots/coman/actuators.yaml
  as_built: ../robots/coman/as_built.yaml
pc_link: {latency_ns: 1000000}   # PC <-> bus one CAN cycle each way

boards:
  # (boards also offer friction_estimate_limit_nm, a clamp on eq. 3's estimate; tested here
  # and left off: at 3 N·m stance fell, at 10 N·m the squat collapsed — the estimate's large
  # transients while a joint moves are real compensation of what eq. 1 does not model)
  torque_law: {law: ffp, kp_v_per_nm: 4.0, coulomb_factor: 0.95}
  watchdog_timeout_ms: 20

plant:
  # the robot as built, within the tolerances of files.as_built (what each comes from is
  # said there); the controllers know only the nominal robot. `as_built: off`: the nominal one
  as_built: {seed: 1}
  imu: {rate_hz: 200, yaw_drift_rad_s: 0.01, yaw_noise_std_rad: 0.005}

# Rerun (--rerun save|spawn|serve): the robot in 3D at 60 frames per simulated second, the
# ~270 plotted signals at 200 Hz (5 ms; every tick would cost ~15 % of the in-process RTF,
# `hil bench`'s telemetry figures); `ghost` places the translucent estimate.
telemetry: {rate_3d_hz: 60, plot_hz: 200, ghost: staged}

pc:
  controller: whole_body
  estimator_in_loop: staged
  # joints not in the motion: stiff position control on the board (the paper's arms)
  position_joints: [RShSag, RShLat, RShYaw, RElbj, LShSag, LShLat, LShYaw, LElbj]
  posture: {kp: 20.0, kd: 8.0}
  estimators:
    # Stage 1 trusts the IMU-integrated velocity (eq. 7) over ~0.5 s per foot: the kinematic
    # velocity of eq. 6 comes from the pre-spring encoders and carries the rotor/spring modes;
    # at the estimator's default (20 ms) the QP loop oscillated (tested: ref torque std 1.8 N·m
    # at 2e5, 0.2 N·m at 1e6)
    stage1: {q_velocity_ref: [1.0e6, 1.0e6, 1.0e6]}
  # velocities of the motor encoders low-passed on the PC: unfiltered, the ~80 Hz content of
  # the rotor-spring modes made the QP + on-board loop oscillate within 30 ms (tested). At
  # 30 Hz a 57 Hz limit cycle (PC PD laws -> on-board FF+P -> rotor -> motor encoder) set in
  # once the knees carried the squat's load: knee voltage banging between the +-24 V limits,
  # CoM 2.3 cm below its reference. 20 Hz is the first rate tested that is stable there
  # (as is halving the boards' kp); 15 Hz keeps a margin (squat CoM RMS 2.0 mm, tested)
  joint_velocity_filter_hz: 15.0
  # the kinematic estimator has no IMU to blend its leg-chain base velocity with (tested on
  # stance with it in the loop: unfiltered it fell within 1 s; at 5 Hz it stands)
  kinematic_base_velocity_filter_hz: 5.0
  wbc:
    contacts:
      - {name: l_foot, frame: l_sole}
      - {name: r_foot, frame: r_sole}
    tasks:
      - {name: com, kind: com, kp_per_s2: 60.0, kd_per_s: 15.0}
      - {name: torso, kind: orientation, frame: torso, kp_per_s2: 60.0, kd_per_s: 15.0}
      - {name: waist, kind: orientation, frame: imu, kp_per_s2: 30.0, kd_per_s: 10.0, weight: 100.0}
      - {name: l_foot_swing, kind: pose, frame: l_sole, kp_per_s2: 100.0, kd_per_s: 20.0}
      - {name: r_foot_swing, kind: pose, frame: r_sole, kp_per_s2: 100.0, kd_per_s: 20.0}

fell_base_height_m: 0.35
