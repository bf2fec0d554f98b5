"""The robots' descriptions, one folder per robot: its MJCF and the module that builds it.

``coman``: the COMAN humanoid, its MJCF generated from ``configs/robots/coman/parameters.yaml``
and committed. ``rig``: the single-joint test rig, compiled from its MJCF and a
:class:`plant.config.RigConfig`. Each robot's CAN wiring and actuator files live beside the
other configuration, in ``configs/robots/<robot>/``.
"""
