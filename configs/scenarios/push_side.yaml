# Push recovery: a 5 N·s push on the waist from the side (force along +y) at t = 3 s.
extends: defaults.yaml
name: push_side
description: 5 N·s sideways push on the waist at 3 s
plant:
  pushes: [{at_s: 3.0, duration_s: 0.1, force_n: 50.0, direction: [0.0, 1.0, 0.0], body: Waist}]
# Bounds as push_front (sideways the support is wider: 0.145 m between sole centres).
bounds: {com_rms_error_m: 0.02, torso_rms_error_rad: 0.08, max_foot_slip_m: 0.02}
