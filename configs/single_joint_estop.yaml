# The default bench hit by an E-STOP: at 0.5 s the PC sends one ESTOP frame (DBC ESTOP, id 0,
# a broadcast) on the rig's bus. The board acts on it in the tick it arrives (the next tick,
# one CAN cycle, with this file's pc_link latency 0): state ESTOP, the ESTOP fault bit
# latched, mode DAMPING (v = -kd * velocity), until an ENABLE(clear_faults), never sent here.
extends: single_joint.yaml
name: single_joint_estop
description: the rig tracking a sine, then an E-STOP frame; every board damps
duration_s: 1.0
faults: {estop_at_s: 0.5}
