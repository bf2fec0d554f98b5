# The single-joint test rig's CAN wiring: one joint on one CAN FD bus (1 Mbit/s arbitration,
# 5 Mbit/s data, a 1 kHz command + status cycle). The rig has no model file: its joints are
# the ones placed here.
defaults: {fd: true, arbitration_bitrate: 1000000, data_bitrate: 5000000, cycle_hz: 1000}
buses:
  rig: [joint]
