# COMAN's CAN wiring: one bus per limb (ARCHITECTURE.md §4), CAN FD 1 Mbit/s arbitration,
# 5 Mbit/s data, a 1 kHz command + status cycle. Node ids are per bus (1..8), in joint order.
# Try `fd: false` (classic CAN 1 Mbit/s): the loader rejects the leg buses, whose six joints
# need 2.4 ms of wire per 1 ms cycle.
robot_parameters: parameters.yaml
defaults: {fd: true, arbitration_bitrate: 1000000, data_bitrate: 5000000, cycle_hz: 1000}
buses:
  left_leg: [LHipSag, LHipLat, LHipYaw, LKneeSag, LAnkLat, LAnkSag]
  right_leg: [RHipSag, RHipLat, RHipYaw, RKneeSag, RAnkLat, RAnkSag]
  waist: [WaistSag, WaistLat, WaistYaw]
  left_arm: [LShSag, LShLat, LShYaw, LElbj]
  right_arm: [RShSag, RShLat, RShYaw, RElbj]
