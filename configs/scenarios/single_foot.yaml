# Single-foot balance (paper §V.B): the CoM moves over the left foot's centre (2 s), the
# right foot leaves the floor at 3 s and is lifted 3 cm, the robot balances on one foot.
extends: defaults.yaml
name: single_foot
description: shift the CoM over the left foot, lift the right foot, balance on one foot
pc:
  motions:
    - task: com
      trajectories: [{kind: move, start_s: 0.5, duration_s: 2.0, offset: [0.02, 0.072, 0.0]}]
    - task: r_foot_swing
      trajectories: [{kind: move, start_s: 3.1, duration_s: 1.0, offset: [0.0, 0.0, 0.03]}]
  contact_events: [{at_s: 3.0, contact: r_foot, active: false}]
# Bounds: the CoM reference itself moves 7.5 cm; tracking lag during the shift and the
# transfer of weight give errors of ~1 cm; on one foot the sole is 10 cm wide. 1.5 cm RMS CoM,
# 0.08 rad RMS torso, 1 cm slip of the stance foot.
bounds: {com_rms_error_m: 0.015, torso_rms_error_rad: 0.08, max_foot_slip_m: 0.01}
