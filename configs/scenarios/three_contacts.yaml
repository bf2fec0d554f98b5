# Balance on three contacts (paper §V.B): the right hand is lowered onto a fixed support in
# front of the robot (a table top 1 cm under the forearm's lowest point) and, from 2.5 s, leans
# on it as a point contact (eq. 13: a 3-D force in a friction pyramid, like the paper's hand
# tips). The right arm is torque controlled; the left arm stays in stiff position control.
# The right elbow starts bent at -0.8 rad (the other scenarios: -0.3): near the straight
# elbow (its end stop at 0) the hand's vertical motion is close to singular, and lowering the
# hand from -0.3 drove the elbow into the stop and the arm into a chatter that tipped the
# robot over (tested: fell at 2.7 s). The shoulder yaw stays in position control: with the
# three other joints the hand's position is fully determined, and the yaw's link (1e-3 kg m²
# about the upper arm's axis) wandered ±0.5 rad in the arm's null space under torque control.
extends: defaults.yaml
name: three_contacts
description: right hand on a fixed support, both feet on the floor
plant:
  initial:
    # the default standing pose (plant.config.InitialState) with the right elbow at -0.8
    joint_positions_rad: {RHipSag: -0.25, LHipSag: -0.25, RKneeSag: 0.5, LKneeSag: 0.5, RAnkSag: -0.25, LAnkSag: -0.25, RElbj: -0.8, LElbj: -0.3}
  supports:
    # a table top (a world box needs no legs): 12 x 12 x 4.8 cm, its top at 0.444 m, 1 cm
    # under the forearm's lowest point; clear of the right foot and thigh (the plant refuses
    # a support touching the robot in the initial pose: a floor-standing box here did)
    - {name: support, position_m: [0.17, -0.1558, 0.42], half_size_m: [0.06, 0.06, 0.024]}
pc:
  position_joints: [LShSag, LShLat, LShYaw, LElbj, RShYaw]
  motions:
    - task: r_hand_swing
      trajectories: [{kind: move, start_s: 0.5, duration_s: 1.5, offset: [0.0, 0.0, -0.016]}]
  contact_events: [{at_s: 2.5, contact: r_hand, active: true}]
  wbc:
    contacts:
      - {name: l_foot, frame: l_sole}
      - {name: r_foot, frame: r_sole}
      - {name: r_hand, frame: r_wrist, kind: point, normal_in_world: [0.0, 0.0, 1.0], min_normal_force_n: 10.0, friction_coefficient: 0.5}
    tasks:
      - {name: com, kind: com, kp_per_s2: 60.0, kd_per_s: 15.0}
      - {name: torso, kind: orientation, frame: torso, kp_per_s2: 60.0, kd_per_s: 15.0}
      - {name: waist, kind: orientation, frame: imu, kp_per_s2: 30.0, kd_per_s: 10.0, weight: 100.0}
      - {name: r_hand_swing, kind: position, frame: r_wrist, kp_per_s2: 100.0, kd_per_s: 20.0}
      - {name: l_foot_swing, kind: pose, frame: l_sole, kp_per_s2: 100.0, kd_per_s: 20.0}
      - {name: r_foot_swing, kind: pose, frame: r_sole, kp_per_s2: 100.0, kd_per_s: 20.0}
# The hand leans at least 10 N on the table (docs/design-notes.md has what was measured).
# Bounds: the hand takes a few N once in contact and shifts the load between the feet; we
# allow 1 cm RMS CoM, 0.05 rad RMS torso, 1 cm slip.
bounds: {com_rms_error_m: 0.01, torso_rms_error_rad: 0.05, max_foot_slip_m: 0.01}
