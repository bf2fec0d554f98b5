# Push recovery (paper §V.B): a 5 N·s push on the waist from behind (force along +x, the
# robot's front), 50 N for 0.1 s at t = 3 s; the robot balances with its Cartesian PD only.
extends: defaults.yaml
name: push_front
description: 5 N·s push forward on the waist at 3 s
plant:
  pushes: [{at_s: 3.0, duration_s: 0.1, force_n: 50.0, direction: [1.0, 0.0, 0.0], body: Waist}]
# Bounds: the push displaces the CoM by a few cm for ~0.5 s (paper Fig. 6 shows CoM
# excursions of 2-5 cm); averaged over 10 s we allow 2 cm RMS CoM, 0.08 rad RMS torso.
bounds: {com_rms_error_m: 0.02, torso_rms_error_rad: 0.08, max_foot_slip_m: 0.02}
