"""The caller's arrays as the native module takes them: dtype, shape and
contiguity normalised (no copy when they already match), or a ValueError
naming the array."""
from __future__ import annotations

from typing import Optional, Sequence

import numpy as np


def checked_array(name: str, value, dtype, shape: Sequence[Optional[int]]) -> np.ndarray:
    """value as a C-contiguous array of dtype and shape (None = any length)."""
    try:
        array = np.asarray(value)
    except Exception as error:  # e.g. ragged lists
        raise ValueError(f"{name}: not an array ({error})") from None
    kind = np.dtype(dtype).kind
    if array.size and kind in "ui" and array.dtype.kind not in "ui":
        raise ValueError(f"{name}: expected integers, got {array.dtype}")
    if array.size and kind == "f" and array.dtype.kind not in "fiu":
        raise ValueError(f"{name}: expected numbers, got {array.dtype}")
    if kind in "ui" and array.dtype.kind == "i" and array.size and array.min() < 0:
        if np.dtype(dtype).kind == "u":
            first = int(np.argwhere(array.reshape(len(array), -1) < 0)[0][0]) if array.ndim else 0
            raise ValueError(f"{name}: index {first} is negative")
    if len(shape) != array.ndim or any(s is not None and s != n for s, n in zip(shape, array.shape)):
        expected = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"
        raise ValueError(f"{name}: expected shape {expected}, got {array.shape}")
    return np.ascontiguousarray(array, dtype=dtype)
