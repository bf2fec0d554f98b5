"""The single-joint test rig: its MJCF (:data:`MJCF`) and the compiled model for a
:class:`plant.config.RigConfig` (:func:`build_model`)."""

from __future__ import annotations

from plant.robots.rig.model import MJCF, build_model, link_inertia_about_axis

__all__ = ["MJCF", "build_model", "link_inertia_about_axis"]
