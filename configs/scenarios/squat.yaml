# Squat (paper §V.B): the CoM goes down and up 4 cm at 0.4 Hz, torso upright.
extends: defaults.yaml
name: squat
description: CoM height sine, 4 cm amplitude at 0.4 Hz
pc:
  motions:
    - task: com
      trajectories: [{kind: sine, start_s: 0.5, axis: [0.0, 0.0, 1.0], amplitude: 0.04, frequency_hz: 0.4, fade_s: 1.0}]
# Bounds: a moving vertical reference at 0.4 Hz with the low Cartesian gains lags a few mm;
# 1 cm RMS CoM, 0.05 rad RMS torso, 1 cm slip.
bounds: {com_rms_error_m: 0.01, torso_rms_error_rad: 0.05, max_foot_slip_m: 0.01}
