# Circular hand motion (paper §V.B): both hands are raised in front of the body (elbows
# bent, 1.5 s), then draw 3 cm circles in the sagittal plane at 0.5 Hz while the robot
# balances; the arms are in the motion (torque controlled). Eq. 13 has no joint-position
# limits: circles from the hanging pose drove the shoulders (frontal plane) or the elbows
# (sagittal plane, the elbow extends to its 0 rad stop) into their limits, and it fell.
extends: defaults.yaml
name: circle_hands
description: hands raised in front, 3 cm sagittal circles at 0.5 Hz
pc:
  position_joints: []
  motions:
    - task: l_hand
      trajectories:
        - {kind: move, start_s: 0.5, duration_s: 1.5, offset: [0.12, 0.0, 0.15]}
        - {kind: circle, start_s: 2.5, axis: [0.0, 1.0, 0.0], amplitude: 0.03, frequency_hz: 0.5, fade_s: 1.0}
    - task: r_hand
      trajectories:
        - {kind: move, start_s: 0.5, duration_s: 1.5, offset: [0.12, 0.0, 0.15]}
        - {kind: circle, start_s: 2.5, axis: [0.0, 1.0, 0.0], amplitude: 0.03, frequency_hz: 0.5, fade_s: 1.0}
  wbc:
    tasks:
      - {name: com, kind: com, kp_per_s2: 60.0, kd_per_s: 15.0}
      - {name: torso, kind: orientation, frame: torso, kp_per_s2: 60.0, kd_per_s: 15.0}
      - {name: waist, kind: orientation, frame: imu, kp_per_s2: 30.0, kd_per_s: 10.0, weight: 100.0}
      - {name: l_hand, kind: position, frame: l_wrist, kp_per_s2: 100.0, kd_per_s: 20.0}
      - {name: r_hand, kind: position, frame: r_wrist, kp_per_s2: 100.0, kd_per_s: 20.0}
      - {name: l_foot_swing, kind: pose, frame: l_sole, kp_per_s2: 100.0, kd_per_s: 20.0}
      - {name: r_foot_swing, kind: pose, frame: r_sole, kp_per_s2: 100.0, kd_per_s: 20.0}
# Bounds: the arms' motion shakes the CoM by a few mm; 1 cm RMS CoM, 0.05 rad RMS torso.
bounds: {com_rms_error_m: 0.01, torso_rms_error_rad: 0.05, max_foot_slip_m: 0.01}
