# Rotation about the vertical axis (paper Fig. 4e-f): pelvis and torso yaw together, 0.3 rad
# at 0.5 Hz, over the feet (the hips' yaw joints turn the whole upper body). At 1 Hz the
# reaction moments tilt and roll the feet on their soft soles: the staged estimator (in the
# loop) builds the legs' chains from the CoP and keeps yaw and CoM height (Fig. 4e, Fig. 5).
extends: defaults.yaml
name: yaw_0p5hz
description: pelvis + torso yaw sine, 0.3 rad at 0.5 Hz (Fig. 4e)
pc:
  motions:
    - task: torso
      trajectories: [{kind: sine, start_s: 0.5, axis: [0.0, 0.0, 1.0], amplitude: 0.3, frequency_hz: 0.5, fade_s: 1.0}]
    - task: waist
      trajectories: [{kind: sine, start_s: 0.5, axis: [0.0, 0.0, 1.0], amplitude: 0.3, frequency_hz: 0.5, fade_s: 1.0}]
# Bounds: Fig. 4e shows yaw tracked within ~0.05 rad and the CoM within ~1 cm while rotating;
# we allow 0.1 rad RMS torso, 1.5 cm RMS CoM, 1.5 cm foot slip.
bounds: {com_rms_error_m: 0.015, torso_rms_error_rad: 0.1, max_foot_slip_m: 0.015}
