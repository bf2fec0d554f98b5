"""The plant component's stepping contract: the reset guard, the one-tick-at-a-time check and
the MuJoCo accessors (time semantics: see :mod:`plant.plant`)."""

from __future__ import annotations

import mujoco

from plant.errors import PlantInputError


class TickedPlant:
    """Base of :class:`plant.plant.Plant`. It sets ``_config`` (None until ``reset``),
    ``_model``, ``_data``, ``_period_ns``, ``_n_sub`` and ``_t_ns`` (None before the first
    step) in ``reset``."""

    _config: object | None = None
    _model: mujoco.MjModel
    _data: mujoco.MjData
    _period_ns: int
    _n_sub: int
    _t_ns: int | None

    def _require_reset(self) -> None:
        if self._config is None:
            raise PlantInputError(f"{type(self).__name__}: call reset(config) before using it")

    def _next_tick(self, t_ns: int) -> int | None:
        """Check ``t_ns`` is the next tick; returns the previous tick's time (None at t = 0)."""
        self._require_reset()
        last = self._t_ns
        expected = 0 if last is None else last + self._period_ns
        if t_ns != expected:
            raise PlantInputError(
                f"plant.step: expected t_ns={expected} (the next tick of {self._period_ns} ns), "
                f"got {t_ns}; the plant only advances one tick at a time"
            )
        return last

    @property
    def model(self) -> mujoco.MjModel:
        """The compiled MuJoCo model (for telemetry: the 3D view)."""
        self._require_reset()
        return self._model

    @property
    def data(self) -> mujoco.MjData:
        self._require_reset()
        return self._data

    @property
    def tick_period_ns(self) -> int:
        self._require_reset()
        return self._period_ns

    @property
    def substeps_per_tick(self) -> int:
        self._require_reset()
        return self._n_sub
