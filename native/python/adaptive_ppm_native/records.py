"""The scene's records (materials, lobes, lights, textures, images, the world) and the camera's:
numpy structured arrays whose layout, defaults and rules the native module
declares (native/src/scene_records.h). Nothing here repeats a field."""
from __future__ import annotations

from typing import Optional

import numpy as np

from . import _core

RECORD_KINDS = tuple(_core.RECORD_LAYOUTS)


def _layout(kind: str) -> dict:
    try:
        return _core.RECORD_LAYOUTS[kind]
    except KeyError:
        raise ValueError(f"no record kind {kind!r}; the kinds are {', '.join(RECORD_KINDS)}") from None


_DTYPES = {
    kind: np.dtype({
        "names": [f[0] for f in layout["fields"]],
        "formats": [np.dtype(("<f4" if f[1] == "f" else "<i4", f[2])) for f in layout["fields"]],
        "offsets": [f[3] for f in layout["fields"]],
        "itemsize": layout["itemsize"],
    })
    for kind, layout in _core.RECORD_LAYOUTS.items()
}


def record_dtype(kind: str) -> np.dtype:
    """The numpy dtype of a record kind, laid out as the native struct."""
    _layout(kind)
    return _DTYPES[kind]


def record_fields(kind: str) -> list[tuple]:
    """(name, type, shape, rule, meaning) of each field of a record kind, as the native module declares them."""
    return [(f[0], "float32" if f[1] == "f" else "int32", f[2], f[4], f[5]) for f in _layout(kind)["fields"]]


def records(kind: str, rows=(), count: Optional[int] = None) -> np.ndarray:
    """A structured array of `kind` records holding the native defaults, then each row's values.

    rows: dicts of field -> value (missing fields keep their default); or count: that many defaults."""
    layout = _layout(kind)
    rows = list(rows)
    n = len(rows) if count is None else count
    if count is not None and rows and count != len(rows):
        raise ValueError(f"{layout['table']}: count {count} but {len(rows)} rows")
    out = np.frombuffer(layout["default"] * n, dtype=_DTYPES[kind]).copy()
    dtype = _DTYPES[kind]
    for index, row in enumerate(rows):
        if not isinstance(row, dict):
            raise ValueError(f"{layout['table']}: row {index} is not a dict of fields, got {type(row).__name__}")
        for name, value in row.items():
            if name not in dtype.names:
                raise ValueError(f"{layout['table']}: row {index} has no field {name!r} "
                                 f"(the {kind} fields: {', '.join(dtype.names)})")
            where = f"{layout['table']}.{name}: index {index}"
            try:
                array = np.asarray(value)
                if dtype[name].base.kind == "i":  # an int32 field takes whole numbers only, in range
                    if array.dtype.kind not in "iub" and not (array.dtype.kind == "f" and
                                                             np.all(np.isfinite(array) & (array == np.round(array)))):
                        raise ValueError(f"expected whole numbers, got {value!r}")
                    if array.size and (array.min() < -2**31 or array.max() >= 2**31):
                        raise ValueError(f"{value!r} is out of the int32 range")
                out[index][name] = array
            except (TypeError, ValueError, OverflowError) as error:
                raise ValueError(f"{where}: {error}") from None
    return out


def record_table(kind: str, value, single: bool = False) -> np.ndarray:
    """value (a records() array, a structured array with some of the fields, or rows) as the native
    records' bytes; single: exactly one record (the world)."""
    layout = _layout(kind)
    table = layout["table"]
    dtype = _DTYPES[kind]
    if isinstance(value, dict):
        value = [value]
    if isinstance(value, np.ndarray) and value.dtype.names is not None:
        if value.dtype != dtype:  # fields by name, the rest at their defaults
            array = np.atleast_1d(value)
            converted = records(kind, count=len(array))
            for name in array.dtype.names:
                if name not in dtype.names:
                    raise ValueError(f"{table}: no field {name!r} (the {kind} fields: {', '.join(dtype.names)})")
                converted[name] = array[name]
            value = converted
        array = np.ascontiguousarray(np.atleast_1d(value))
    elif isinstance(value, np.ndarray):
        raise ValueError(f"{table}: expected {kind} records (adaptive_ppm_native.records({kind!r}, ...)), "
                         f"got an array of {value.dtype}")
    else:
        try:
            array = records(kind, value)
        except TypeError:
            raise ValueError(f"{table}: expected {kind} records or rows of them (dicts)") from None
    if array.ndim != 1:
        raise ValueError(f"{table}: expected one dimension of records, got shape {array.shape}")
    if single and len(array) != 1:
        raise ValueError(f"{table}: expected one record, got {len(array)}")
    return array.view(np.uint8)
