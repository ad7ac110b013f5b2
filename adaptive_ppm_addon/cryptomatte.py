"""Cryptomatte (Object, Material, Asset) as Blender reads it: the ids, the passes and the metadata.

An id is the 32-bit MurmurHash3 (x86, seed 0) of a name, its bits read as a float with the
exponent kept off 0 and 255 (no denormal, infinity or NaN): the Cryptomatte specification's
uint32_to_float32, which Blender's Cryptomatte node and Cycles follow. The names are Cycles':
the object's, the material's (Cycles' "default_surface" for none), and the asset's, the topmost
parent of the object (an instance's own object, not its instancer: Cycles' manifest says so).
The engine writes each pixel's most covering ids (data_passes.h) into passes CryptoObject00, 01, ... of (id, coverage, id, coverage), and the
render result carries the layer's name and manifest, as Cycles' do.

The hash is written here, not taken from a library: the add-on runs in the user's Blender,
which has no PyPI package for it.
"""
import json
import math
import struct

# (view layer property, layer name, Renderer.data_passes keyword)
LAYERS = (
    ("use_pass_cryptomatte_object", "CryptoObject", "cryptomatte_object"),
    ("use_pass_cryptomatte_material", "CryptoMaterial", "cryptomatte_material"),
    ("use_pass_cryptomatte_asset", "CryptoAsset", "cryptomatte_asset"),
)
PROPERTIES = tuple(layer[0] for layer in LAYERS)
NO_MATERIAL = "default_surface"  # Cycles' shader of faces without a material


def murmur3_32(data: bytes, seed: int = 0) -> int:
    """MurmurHash3_x86_32 of `data`."""
    mask = 0xFFFFFFFF
    c1, c2 = 0xCC9E2D51, 0x1B873593
    h = seed & mask
    whole = len(data) - len(data) % 4
    for (k,) in struct.iter_unpack("<I", data[:whole]):
        k = (k * c1) & mask
        k = ((k << 15) | (k >> 17)) & mask
        h ^= (k * c2) & mask
        h = ((h << 13) | (h >> 19)) & mask
        h = (h * 5 + 0xE6546B64) & mask
    tail = data[whole:]
    if tail:
        k = int.from_bytes(tail, "little")
        k = (k * c1) & mask
        k = ((k << 15) | (k >> 17)) & mask
        h ^= (k * c2) & mask
    h ^= len(data)
    h ^= h >> 16
    h = (h * 0x85EBCA6B) & mask
    h ^= h >> 13
    h = (h * 0xC2B2AE35) & mask
    return h ^ (h >> 16)


def hash_of(name: str) -> int:
    return murmur3_32(name.encode("utf-8"))


def id_of(name: str) -> float:
    """The name's id, as the float the passes hold."""
    h = hash_of(name)
    exponent = min(max((h >> 23) & 0xFF, 1), 254)
    bits = (h & 0x807FFFFF) | (exponent << 23)
    return struct.unpack("<f", struct.pack("<I", bits))[0]


def asset_name(obj):
    """The name of an object's asset: its topmost parent."""
    while obj.parent is not None:
        obj = obj.parent
    return obj.name


def levels(view_layer):
    """Ids per pixel: Cryptomatte > Levels rounded up to whole passes of two, at most 16."""
    return 2 * math.ceil(min(view_layer.pass_cryptomatte_depth, 16) / 2)


def enabled(view_layer):
    """(layer name, data_passes keyword, pass names) of the layers the view layer asks for."""
    count = levels(view_layer) // 2
    return [(name, keyword, [f"{name}{i:02d}" for i in range(count)])
            for prop, name, keyword in LAYERS if getattr(view_layer, prop, False)]


def metadata(view_layer_name, layer, names):
    """The render result's fields of one layer: {field: value}, as Cycles writes them (Blender's
    Cryptomatte node finds the layer by them)."""
    full = f"{view_layer_name}.{layer}"
    prefix = f"cryptomatte/{hash_of(full):08x}"[:-1] + "/"  # the layer's key: the first 7 hex digits
    # Names as they are (Blender's manifest reader does not decode \u escapes).
    manifest = json.dumps({name: f"{hash_of(name):08x}" for name in sorted(names)}, separators=(",", ":"),
                          ensure_ascii=False)
    return {prefix + "name": full, prefix + "hash": "MurmurHash3_32", prefix + "conversion": "uint32_to_float32",
            prefix + "manifest": manifest}
