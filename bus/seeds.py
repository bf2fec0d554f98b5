"""Per-component seeds derived from (run seed, component name) with hashlib.

Never ``hash()``: Python randomises string hashes per process, which would break the
in-process vs multi-process bit-identity of traces.
"""

from __future__ import annotations

import hashlib

import numpy as np


def derive_seed(run_seed: int, name: str) -> int:
    """A 64-bit seed for component ``name`` of a run seeded with ``run_seed``."""
    digest = hashlib.sha256(f"{int(run_seed)}/{name}".encode()).digest()
    return int.from_bytes(digest[:8], "little")


def rng_for(run_seed: int, name: str) -> np.random.Generator:
    """A numpy Generator (PCG64) for component ``name``; same inputs give the same stream."""
    return np.random.Generator(np.random.PCG64(derive_seed(run_seed, name)))
