# yaw_1hz with the simple kinematic estimator in the loop (paper Fig. 4f): the feet tilt and
# the fixed-foot chain misreads the base, so torso and CoM tracking get worse than yaw_1hz.
extends: yaw_1hz.yaml
name: yaw_1hz_kinematic
description: yaw_1hz with the kinematic estimator in the loop (Fig. 4f)
pc:
  estimator_in_loop: kinematic
# Bounds: looser than yaw_1hz by design (Fig. 4f shows the degradation): 3 cm RMS CoM,
# 0.15 rad RMS torso, 2 cm slip.
bounds: {com_rms_error_m: 0.03, torso_rms_error_rad: 0.15, max_foot_slip_m: 0.02}
