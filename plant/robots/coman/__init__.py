"""COMAN: the committed MJCF (:data:`MJCF`) and its generator (:func:`build_mjcf`, run
``python -m plant.robots.coman`` to regenerate it from :data:`PARAMS`)."""

from __future__ import annotations

from plant.robots.coman.model import MJCF, PARAMS, build_mjcf

__all__ = ["MJCF", "PARAMS", "build_mjcf"]
