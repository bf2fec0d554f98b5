# Balance on three contacts (paper §V.B): the right hand is lowered onto a fixed support in
# front of the robot (a box whose top is 1 cm under the forearm's end) and, from 2.5 s, leans
# on it as a point contact (eq. 13: a 3-D force in a friction pyramid, like the paper's hand
# tips). The right arm is torque controlled; the left arm stays in stiff position control.
extends: defaults.yaml
name: three_contacts
description: right hand on a fixed support, both feet on the floor
plant:
  supports:
    - {name: support, position_m: [0.08, -0.1558, 0.19], half_size_m: [0.06, 0.06, 0.20]}
pc:
  position_joints: [LShSag, LShLat, LShYaw, LElbj]
  motions:
    - task: r_hand_swing
      trajectories: [{kind: move, start_s: 0.5, duration_s: 1.5, offset: [0.0, 0.0, -0.016]}]
  contact_events: [{at_s: 2.5, contact: r_hand, active: true}]
  wbc:
    contacts:
      - {name: l_foot, frame: l_sole}
      - {name: r_foot, frame: r_sole}
      - {name: r_hand, frame: r_wrist, kind: point, normal_in_world: [0.0, 0.0, 1.0], min_normal_force_n: 2.0, friction_coefficient: 0.5}
    tasks:
      - {name: com, kind: com, kp_per_s2: 60.0, kd_per_s: 15.0}
      - {name: torso, kind: orientation, frame: torso, kp_per_s2: 60.0, kd_per_s: 15.0}
      - {name: waist, kind: orientation, frame: imu, kp_per_s2: 30.0, kd_per_s: 10.0, weight: 100.0}
      - {name: r_hand_swing, kind: position, frame: r_wrist, kp_per_s2: 100.0, kd_per_s: 20.0}
      - {name: l_foot_swing, kind: pose, frame: l_sole, kp_per_s2: 100.0, kd_per_s: 20.0}
      - {name: r_foot_swing, kind: pose, frame: r_sole, kp_per_s2: 100.0, kd_per_s: 20.0}
# Bounds: the hand takes a few N once in contact and shifts the load between the feet; we
# allow 1 cm RMS CoM, 0.05 rad RMS torso, 1 cm slip.
bounds: {com_rms_error_m: 0.01, torso_rms_error_rad: 0.05, max_foot_slip_m: 0.01}
