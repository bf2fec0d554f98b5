# The default bench with deliberate bad input from the PC: a malformed (wrong-length) command,
# a frame with an id in no protocol table, a NaN torque command, an out-of-range command, and
# 100 ms of silence that must trip the board's 20 ms watchdog (latched COMM_TIMEOUT, DAMPING)
# until the PC clears it with ENABLE(clear_faults) 0.3 s later.
extends: single_joint.yaml
name: single_joint_bad_input
description: the rig under malformed, unknown, NaN, out-of-range and missing commands
duration_s: 3.0
pc_link: {latency_ns: 1000000}   # one CAN cycle each way (the default link)
plant:
  rig: {hand: []}
pc:
  trajectory: {kind: sine, amplitude: 0.2, frequency_hz: 1.0, start_s: 0.05, fade_in_s: 0.5}
  injections:
    - {at_s: 0.5, kind: malformed}
    - {at_s: 0.7, kind: unknown_id}
    - {at_s: 0.9, kind: nan_command}
    - {at_s: 1.1, kind: out_of_range}
    - {at_s: 1.5, kind: silence, duration_s: 0.1, reenable_after_s: 0.3}
