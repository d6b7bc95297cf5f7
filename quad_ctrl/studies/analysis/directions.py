"""Disturbance directions of the L2-gain search: complex unit 3-vectors (x, y, z body axes).

A direction v drives d_i(t) = A |v_i| sin(2 pi f t + phi0 + arg v_i). For a linear loop at
frequency f, the mean-square gain along v is gain^2 = v^H M v / v^H v with M = G^H G the
Gram matrix of the 9 x 3 frequency response G from d to z = [Y; omega; u]; nine gains (the
three axes and the axis pairs in phase and 90 deg apart) determine M, whose top eigenvector is
the worst direction (the largest right singular vector of G).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

__all__ = ["m_directions", "m_from_gains", "normalise", "top_direction"]

C128 = NDArray[np.complex128]


def m_directions() -> list[C128]:
    """The nine unit directions from whose gains M = G^H G is rebuilt (axes first)."""
    eye = np.eye(3, dtype=np.complex128)
    dirs = [eye[i] for i in range(3)]
    for i, j in ((0, 1), (0, 2), (1, 2)):
        dirs.append((eye[i] + eye[j]) / math.sqrt(2.0))
        dirs.append((eye[i] + 1j * eye[j]) / math.sqrt(2.0))
    return dirs


def m_from_gains(g: list[float | None]) -> NDArray[np.complex128] | None:
    """M from the nine gains of :func:`m_directions` (None if any is missing)."""
    if any(v is None for v in g):
        return None
    g2 = np.asarray(g, dtype=np.float64) ** 2
    m = np.diag(g2[:3]).astype(np.complex128)
    for k, (i, j) in enumerate(((0, 1), (0, 2), (1, 2))):
        half = 0.5 * (g2[i] + g2[j])
        m[i, j] = (g2[3 + 2 * k] - half) + 1j * (half - g2[4 + 2 * k])
        m[j, i] = np.conj(m[i, j])
    return m


def top_direction(m: NDArray[np.complex128]) -> C128:
    """The top eigenvector of the Hermitian M (the worst direction), normalised."""
    _, v = np.linalg.eigh(m)
    return normalise(v[:, -1])


def normalise(v: C128) -> C128:
    """``v`` scaled to unit norm with its largest component real and positive."""
    v = np.asarray(v, dtype=np.complex128)
    v = v / np.linalg.norm(v)
    k = int(np.argmax(np.abs(v)))
    return v * np.exp(-1j * np.angle(v[k]))  # dominant component real positive
