# Squat (paper §V.B): the CoM goes down 4 cm (2.5 s), then up and down 2 cm around that
# height at 0.3 Hz, torso upright. (The standing knees are bent 0.5 rad: rising more than
# ~1.5 cm above the start would straighten them, so the motion stays below the start.)
extends: defaults.yaml
name: squat
description: CoM down 4 cm, then a 2 cm height sine at 0.3 Hz
pc:
  motions:
    - task: com
      trajectories:
        - {kind: move, start_s: 0.5, duration_s: 2.5, offset: [0.0, 0.0, -0.04]}
        - {kind: sine, start_s: 3.0, axis: [0.0, 0.0, 1.0], amplitude: 0.02, frequency_hz: 0.3, fade_s: 1.0}
# Bounds: a moving vertical reference at 0.3 Hz with the low Cartesian gains lags a few mm;
# 1 cm RMS CoM, 0.05 rad RMS torso, 1 cm slip.
bounds: {com_rms_error_m: 0.01, torso_rms_error_rad: 0.05, max_foot_slip_m: 0.01}
