"""Batch-invariant 3-vector helpers: written element-wise, so a vector's result never
depends on how many vectors share the call (unlike a BLAS product over the batch)."""

from __future__ import annotations

import numpy as np


def stack_last(*c) -> np.ndarray:
    """``np.stack(np.broadcast_arrays(*c), axis=-1)`` without its per-call overhead (the
    same values copied into one C-contiguous array)."""
    out = np.empty(np.broadcast(*c).shape + (len(c),), dtype=np.result_type(*c))
    for i, x in enumerate(c):
        out[..., i] = x
    return out


def dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a · b over the last axis, ``(...)``."""
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b over the last axis, ``(..., 3)`` (broadcasting)."""
    a1, a2, a3 = a[..., 0], a[..., 1], a[..., 2]
    b1, b2, b3 = b[..., 0], b[..., 1], b[..., 2]
    return stack_last(a2 * b3 - a3 * b2, a3 * b1 - a1 * b3, a1 * b2 - a2 * b1)
