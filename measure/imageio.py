"""EXR images with a JSON provenance file beside them (OpenImageIO)."""
from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import OpenImageIO as oiio


def write_exr(path, pixels: np.ndarray) -> None:
    """Writes float32 (h, w, c) pixels, row 0 = top, as a float EXR."""
    pixels = np.ascontiguousarray(pixels, dtype=np.float32)
    if pixels.ndim == 2:
        pixels = pixels[:, :, None]
    h, w, c = pixels.shape
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    out = oiio.ImageOutput.create(str(path))
    if out is None:
        raise OSError(f"cannot create {path}: {oiio.geterror()}")
    spec = oiio.ImageSpec(w, h, c, "float")
    spec.attribute("compression", "zip")
    if not out.open(str(path), spec):
        raise OSError(f"cannot open {path}: {out.geterror()}")
    out.write_image(pixels)
    out.close()


def read_exr(path) -> np.ndarray:
    """float32 (h, w, c), row 0 = top, all channels of the first subimage."""
    buf = oiio.ImageBuf(str(path))
    if buf.has_error:
        raise OSError(f"cannot read {path}: {buf.geterror()}")
    return np.asarray(buf.get_pixels(oiio.FLOAT), dtype=np.float32)


def sidecar(path) -> Path:
    return Path(str(path) + ".json") if not str(path).endswith(".exr") else Path(str(path)[:-4] + ".json")


def write_provenance(path, info: dict) -> None:
    """Writes `info` as JSON next to the image `path` (same name, .json)."""
    target = sidecar(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = target.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(info, indent=2, sort_keys=True, default=_jsonable) + "\n")
    os.replace(tmp, target)


def read_provenance(path) -> dict:
    return json.loads(sidecar(path).read_text())


def _jsonable(x):
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(f"not JSON serialisable: {type(x)}")
