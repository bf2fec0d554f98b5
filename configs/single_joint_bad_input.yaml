# The default bench with deliberate bad input from the PC: a malformed (wrong-length) command,
# a frame with an id in no protocol table, a NaN torque command, an out-of-range command, and
# 100 ms of silence that must trip the board's 20 ms watchdog (latched COMM_TIMEOUT, DAMPING)
# until the PC clears it with ENABLE(clear_faults) 0.3 s later.
kind: single_joint
seed: 1
duration_s: 3.0
actuators: actuators.yaml
bus: {name: rig, fd: true}
board:
  node_id: 1
  joint_name: joint
  watchdog_timeout_ms: 20
  torque_law: {law: ffp, kp_v_per_nm: 4.0, coulomb_factor: 0.95}
pc:
  mode: onboard
  trajectory: {kind: sine, amplitude: 0.2, frequency_hz: 1.0}
  outer_pid: {kp_nm_rad: 30.0, kd_nm_s_rad: 1.5, feedforward_inertia_kg_m2: 0.1}
  injections:
    - {at_s: 0.5, kind: malformed}
    - {at_s: 0.7, kind: unknown_id}
    - {at_s: 0.9, kind: nan_command}
    - {at_s: 1.1, kind: out_of_range}
    - {at_s: 1.5, kind: silence, duration_s: 0.1, reenable_after_s: 0.3}
