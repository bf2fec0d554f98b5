# The rig through a PC link that loses, duplicates and reorders frames, each way: 1 ms plus
# a seeded jitter of up to 0.5 ms; 2 % of the frames lost, 3 % delivered twice, 3 % held back
# 4 ms (overtaken by the frames sent after them). Counted per bus and direction
# (can/rig/frames_lost, frames_duplicated, frames_reordered); the same seed gives the same
# outcomes in both runtimes.
extends: single_joint.yaml
name: single_joint_faulty_link
description: the rig through a PC link that loses, duplicates and reorders frames
duration_s: 1.0
pc_link:
  latency_ns: 1000000
  jitter_ns: 500000
  loss_probability: 0.02
  duplicate_probability: 0.03
  reorder_probability: 0.03
  reorder_delay_ns: 4000000
