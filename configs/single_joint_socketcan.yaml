# The single-joint rig with YOUR controller on a kernel CAN interface: as
# single_joint_external.yaml, but the bus `rig` goes to the SocketCAN interface vcan0, so any
# program of this machine reaches the emulated board as it would the real one (candump vcan0;
# examples/external_controller.py --interface socketcan --channel vcan0). Needs a kernel with
# AF_CAN and the interface up (sudo ip link add dev vcan0 type vcan && sudo ip link set up
# vcan0); refused with the reason otherwise. Nobody is waited for on a SocketCAN bus.
extends: single_joint_external.yaml
name: single_joint_socketcan
description: one joint on the test rig, its bus on the kernel's vcan0
pc: {controller: external, socketcan: {rig: vcan0}}
