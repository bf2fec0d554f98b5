# Quiet stance: both feet on the floor, CoM and torso held where they start.
extends: defaults.yaml
name: stance
description: quiet stance on both feet
# Bounds: the paper's robot stands with CoM errors of a few mm; we allow 1 cm RMS CoM,
# 0.05 rad RMS torso and 1 cm foot slip.
bounds: {com_rms_error_m: 0.01, torso_rms_error_rad: 0.05, max_foot_slip_m: 0.01}
