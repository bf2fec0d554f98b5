# Rotation about the vertical axis (paper Fig. 4e-f): pelvis and torso yaw together, 0.3 rad
# at 1.0 Hz, over the feet (the hips' yaw joints turn the whole upper body). The staged
# estimator (in the loop) keeps the yaw better than the kinematic one (Fig. 4e). Here the
# feet tilt only ~0.15 deg (the yaw couple moves the CoP < 1 cm), so the two CoM heights
# differ by less than seed-to-seed noise (Fig. 5 is not reproduced; hil scenarios writes the
# numbers in paper_claims.json). Even at a CoP near the border the sole pad keeps full
# contact and sinks most under the CoP, which favours the kinematic estimator's fixed foot
# centre (tests/plant/test_plant_sole_pad.py).
extends: defaults.yaml
name: yaw_1hz
description: pelvis + torso yaw sine, 0.3 rad at 1.0 Hz (Fig. 4e)
pc:
  motions:
    - task: torso
      trajectories: [{kind: sine, start_s: 0.5, axis: [0.0, 0.0, 1.0], amplitude: 0.3, frequency_hz: 1.0, fade_s: 1.0}]
    - task: waist
      trajectories: [{kind: sine, start_s: 0.5, axis: [0.0, 0.0, 1.0], amplitude: 0.3, frequency_hz: 1.0, fade_s: 1.0}]
# Bounds: Fig. 4e shows yaw tracked within ~0.05 rad and the CoM within ~1 cm while rotating;
# we allow 0.1 rad RMS torso, 1.5 cm RMS CoM, 1.5 cm foot slip.
bounds: {com_rms_error_m: 0.015, torso_rms_error_rad: 0.1, max_foot_slip_m: 0.015}
