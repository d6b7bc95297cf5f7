"""Seeded noise of the closed loop: one splitmix64 stream per vehicle.

A vehicle's stream depends only on its scenario's seed, never on the batch it runs in, so a run
gives the same noise alone or among others.
"""

from __future__ import annotations

import math

import numpy as np

from quad_ctrl.controllers.jit import kernel

__all__ = ["normal", "uniform01"]


@kernel
def _next_u64(rng: np.ndarray, k: int) -> np.uint64:
    z = rng[k] + np.uint64(0x9E3779B97F4A7C15)
    rng[k] = z
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@kernel
def uniform01(rng: np.ndarray, k: int) -> float:
    """A uniform draw in (0, 1) from vehicle k's stream (53-bit resolution)."""
    return (float(_next_u64(rng, k) >> np.uint64(11)) + 0.5) * (1.0 / 9007199254740992.0)


@kernel
def normal(rng: np.ndarray, k: int) -> float:
    """A standard normal draw from vehicle k's stream (Box-Muller)."""
    u1 = uniform01(rng, k)
    u2 = uniform01(rng, k)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)
