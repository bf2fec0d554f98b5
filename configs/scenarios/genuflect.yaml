# Genuflection (paper Fig. 4d): the torso pitches forward and back, 0.3 rad at 0.25 Hz,
# while the CoM stays over the feet.
extends: defaults.yaml
name: genuflect
description: torso pitch sine, 0.3 rad at 0.25 Hz (Fig. 4d)
pc:
  motions:
    - task: torso
      trajectories: [{kind: sine, start_s: 0.5, axis: [0.0, 1.0, 0.0], amplitude: 0.3, frequency_hz: 0.25, fade_s: 1.0}]
# Bounds: Fig. 4d tracks the torso pitch within a few hundredths of a rad; we allow 0.08 rad
# RMS torso and 1.5 cm RMS CoM (the bending torso moves mass that the CoM task compensates).
bounds: {com_rms_error_m: 0.015, torso_rms_error_rad: 0.08, max_foot_slip_m: 0.01}
