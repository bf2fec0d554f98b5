# The default bench on a bad PC link: each way 1 ms plus a seeded uniform jitter of up to
# 3 ms, and 5 % of the frames lost (seeded). Counted per bus at the PC (can/rig/frames_lost,
# frames_delivered); the same seed gives the same drops and delays in both runtimes.
extends: single_joint.yaml
name: single_joint_lossy_link
description: the rig through a PC link with 3 ms jitter and 5 % loss
duration_s: 1.0
pc_link: {latency_ns: 1000000, jitter_ns: 3000000, loss_probability: 0.05}
