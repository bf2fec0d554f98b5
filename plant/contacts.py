"""The contact report of a plant with a floor: which bodies touch the floor, each foot's true
centre of pressure, and the normal force the supports carry (ground truth, telemetry and
scoring only)."""

from __future__ import annotations

import math

import mujoco

from plant.model_setup import PlantIds, support_geoms

Cop = tuple[float, float, float]
Report = tuple[tuple[str, ...], tuple[Cop, ...], float, tuple[float, ...]]
"""Touching bodies, each foot's CoP (m, world), the supports' normal force and each foot's
floor normal force (N)."""


class FloorContacts:
    """Reads MuJoCo's contacts after a forward pass; ``ids`` names the floor and the feet."""

    def __init__(self, model: mujoco.MjModel, ids: PlantIds) -> None:
        assert ids.floor is not None
        self._floor = ids.floor
        self._supports = support_geoms(model, ids.floor)
        self._geom_body: list[int] = model.geom_bodyid.tolist()
        self._body_names = tuple(
            mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) or f"body{b}"
            for b in range(model.nbody)
        )
        self._foot_ids = ids.feet
        self._foot_slot = {b: k for k, b in enumerate(ids.feet)}
        self._pyramidal = int(model.opt.cone) == int(mujoco.mjtCone.mjCONE_PYRAMIDAL)
        self._no_cops = tuple((math.nan, math.nan, math.nan) for _ in ids.feet)
        self._no_normals = tuple(0.0 for _ in ids.feet)

    def read(self, data: mujoco.MjData) -> Report:
        """Bodies touching the floor (body order), each foot's CoP in the world frame (the
        mean of its floor contact points weighted by their normal forces, NaN if none), the
        total normal force on the supports (world geoms other than the floor) and each foot's
        total floor normal force, N."""
        ncon = data.ncon
        nan3 = (math.nan, math.nan, math.nan)
        if ncon == 0:
            return (), self._no_cops, 0.0, self._no_normals
        contact = data.contact
        floor = self._floor
        supports = self._supports
        geom_body = self._geom_body
        foot_slot = self._foot_slot
        bodies: set[int] = set()
        sums = [[0.0, 0.0, 0.0, 0.0] for _ in self._foot_ids]  # Σ f_n, Σ f_n x, y, z
        support_n = 0.0
        pos: list[list[float]] | None = None
        efc: list[float] = []
        adr: list[int] = []
        dims: list[int] = []
        pyramidal = self._pyramidal
        for i, (g1, g2) in enumerate(contact.geom.tolist()):
            on_support = g1 in supports or g2 in supports
            if g1 == floor:
                body = geom_body[g2]
            elif g2 == floor:
                body = geom_body[g1]
            elif not on_support:
                continue
            slot = None if on_support else foot_slot.get(body)
            if not on_support:
                bodies.add(body)
                if slot is None:
                    continue
            if pos is None:
                pos = contact.pos.tolist()
                efc = data.efc_force.tolist()
                adr = contact.efc_address.tolist()
                dims = contact.dim.tolist()
            # normal force: mj_contactForce's decoding (pyramidal: the sum of the cone's
            # 2 (dim - 1) edge forces; elliptic or frictionless: the first row)
            a = adr[i]
            if a < 0:
                continue  # excluded contact (no constraint row)
            fn = sum(efc[a : a + 2 * (dims[i] - 1)]) if pyramidal and dims[i] > 1 else efc[a]
            if slot is None:
                support_n += fn
                continue
            acc = sums[slot]
            x, y, z = pos[i]
            acc[0] += fn
            acc[1] += fn * x
            acc[2] += fn * y
            acc[3] += fn * z
        names = self._body_names
        touching = tuple(names[b] for b in sorted(bodies))
        cops = tuple((a[1] / a[0], a[2] / a[0], a[3] / a[0]) if a[0] > 0.0 else nan3 for a in sums)
        return touching, cops, support_n, tuple(a[0] for a in sums)
