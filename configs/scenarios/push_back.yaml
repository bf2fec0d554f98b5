# Push recovery: a 5 N·s push on the waist from the front (force along -x) at t = 3 s.
extends: defaults.yaml
name: push_back
description: 5 N·s push backward on the waist at 3 s
plant:
  pushes: [{at_s: 3.0, duration_s: 0.1, force_n: 50.0, direction: [-1.0, 0.0, 0.0], body: Waist}]
# Bounds as push_front (paper Fig. 6: CoM excursions of a few cm during recovery).
bounds: {com_rms_error_m: 0.02, torso_rms_error_rad: 0.08, max_foot_slip_m: 0.02}
