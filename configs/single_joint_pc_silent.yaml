# The default bench with a PC that stops talking: nothing reaches the bus over [0.5 s, 0.8 s).
# The board's 20 ms watchdog trips (COMM_TIMEOUT latched, state FAULT, mode DAMPING) and the
# link sinks under damping; at 0.8 s the PC re-enables it by command (ENABLE with
# ClearFaults) and tracking resumes.
extends: single_joint.yaml
name: single_joint_pc_silent
description: the PC falls silent for 0.3 s (watchdog, DAMPING, re-enable by command)
duration_s: 1.5
faults: {pc_silent_from_s: 0.5, pc_silent_until_s: 0.8}
