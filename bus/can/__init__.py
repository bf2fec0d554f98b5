"""CAN: the board protocol (``protocol/humanoid_hil.dbc``) and its codecs, the wire model (bit
timing, arbitration, bus load), the simulated-time endpoint, and the python-can transports
(``hil_memory``, ``virtual``, ``socketcan``; ``hil_zenoh`` lives in :mod:`bus.zenoh`).

Submodules are imported by name (``bus.can.codec``, ``bus.can.endpoint``…): several need
python-can or cantools, which are slow to import.
"""
