# The default single-joint bench scenario (what `make demo` runs).
#
# One COMAN-like joint on the test rig: motor + harmonic drive + series spring + link, one motor
# board on a CAN FD bus (1 / 5 Mbit/s), the PC closing a low-gain position PID that produces
# τ_ref and θ̈_ref for the board's on-board FF+P torque loop (paper eq. 2–4). The link tracks a
# 1 Hz sine; from 2 s to 3.5 s a "hand" holds the link (paper Fig. 4b–c) and then lets go.
name: single_joint
description: one joint on the test rig tracking a 1 Hz sine, held by a hand for 1.5 s
robot: rig
seed: 1
duration_s: 5.0
rates: {physics_hz: 2000, control_hz: 1000}
files:
  buses: robots/rig/buses.yaml
  actuators: robots/rig/actuators.yaml
  as_built: robots/rig/as_built.yaml
pc_link: {latency_ns: 0}

plant:
  # the robot as built, within the tolerances of files.as_built (what each comes from is
  # said there); the controllers know only the nominal robot. `as_built: off`: the nominal one
  as_built: {seed: 1}
  rig:
    link_mass_kg: 1.0
    link_length_m: 0.3
    link_inertia_kg_m2: 0.01
    gravity: false
    hand:
      - {start_s: 2.0, end_s: 3.5, stiffness_nm_rad: 40.0, damping_nm_s_rad: 1.0}
  initial: {joint_positions_rad: {joint: 0.0}}

boards:
  watchdog_timeout_ms: 20
  torque_law:
    law: ffp
    kp_v_per_nm: 4.0
    coulomb_factor: 0.95

pc:
  controller: joint
  mode: onboard
  trajectory: {kind: sine, amplitude: 0.3, frequency_hz: 1.0, start_s: 0.05, fade_in_s: 0.5}
  outer_pid: {kp_nm_rad: 30.0, kd_nm_s_rad: 1.5, feedforward_inertia_kg_m2: 0.1}
