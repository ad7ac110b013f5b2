"""OpenImageDenoise, as the Blender that runs the add-on ships it, through its C API.

Blender 4.2+ (and bpy from PyPI) link OIDN into the process, so the library is
found by its name without a path; a Blender built without it (Debian's 3.4) has
none, and `unavailable_reason()` says so in one sentence. The filter is OIDN's
"RT" (ray-traced images), HDR, guided by the albedo and normal passes as
Cycles and the compositor's Denoise node run it.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import os
import sys

import numpy as np

# OIDN 2's C enums (oidn.h).
_DEVICE_TYPE_CPU = 1
_FORMAT_FLOAT3 = 3
_ERROR_NONE = 0

_LIBRARY_NAMES = {
    "linux": ("libOpenImageDenoise.so.2", "libOpenImageDenoise.so"),
    "darwin": ("libOpenImageDenoise.2.dylib", "libOpenImageDenoise.dylib"),
    "win32": ("OpenImageDenoise.dll",),
}

_library = None
_reason = None


def _blender_library_folders():
    """Where Blender keeps its shared libraries: bpy's lib/ (the PyPI module) or the binary's."""
    folders = []
    bpy = sys.modules.get("bpy")
    if bpy is not None and getattr(bpy, "__file__", None):
        folders.append(os.path.join(os.path.dirname(bpy.__file__), "lib"))
        binary = getattr(getattr(bpy, "app", None), "binary_path", "")
        if binary:
            folders.append(os.path.join(os.path.dirname(binary), "lib"))
    return folders


def _load():
    global _library, _reason
    if _library is not None or _reason is not None:
        return _library
    names = _LIBRARY_NAMES.get(sys.platform, _LIBRARY_NAMES["linux"])
    candidates = list(names) + [os.path.join(folder, name) for folder in _blender_library_folders() for name in names]
    unusable = None
    for candidate in candidates:
        try:
            library = ctypes.CDLL(candidate)
        except OSError:
            continue
        try:
            _declare(library)
        except AttributeError as missing:  # another version (OIDN 1.x lacks oidnSetDeviceInt)
            unusable = f"{candidate} is not OpenImageDenoise 2 ({missing})"
            continue
        _library = library
        return library
    if unusable:
        _reason = f"Denoise needs OpenImageDenoise 2, but {unusable}; the image is left as rendered"
    else:
        _reason = ("Denoise needs OpenImageDenoise, which this Blender does not provide to add-ons "
                   "(Blender 4.2 or later from blender.org does); the image is left as rendered")
    return None


def _declare(library):
    p, s, i = ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int
    signatures = {
        "oidnNewDevice": ([i], p),
        "oidnCommitDevice": ([p], None),
        "oidnSetDeviceInt": ([p, ctypes.c_char_p, i], None),
        "oidnGetDeviceError": ([p, ctypes.POINTER(ctypes.c_char_p)], i),
        "oidnReleaseDevice": ([p], None),
        "oidnNewFilter": ([p, ctypes.c_char_p], p),
        "oidnSetSharedFilterImage": ([p, ctypes.c_char_p, p, i, s, s, s, s, s], None),
        "oidnSetFilterBool": ([p, ctypes.c_char_p, ctypes.c_bool], None),
        "oidnCommitFilter": ([p], None),
        "oidnExecuteFilter": ([p], None),
        "oidnReleaseFilter": ([p], None),
    }
    for name, (arguments, result) in signatures.items():
        function = getattr(library, name)
        function.argtypes, function.restype = arguments, result


def unavailable_reason():
    """None when OpenImageDenoise can run here, else the sentence to show the user."""
    _load()
    return _reason


class DenoiseError(RuntimeError):
    pass


def _rgb(name, image, shape):
    image = np.ascontiguousarray(image, dtype=np.float32)
    if image.shape != shape:
        raise ValueError(f"denoise: {name} is {image.shape}, expected {shape}")
    return image


# Cycles' Denoise > Prefilter (scene.cycles.denoising_prefilter), for the albedo and normal guides:
# 'NONE' takes them as noise-free (OIDN's cleanAux), 'FAST' lets the filter allow for their noise,
# 'ACCURATE' denoises each guide first and then takes it as noise-free.
PREFILTERS = ('NONE', 'FAST', 'ACCURATE')


def denoise(color, albedo=None, normal=None, threads=0, prefilter='FAST'):
    """The OIDN "RT" filter's output (height, width, 3) float32 for an HDR colour image (height, width, 3),
    optionally guided by an albedo and (with the albedo) a normal image of the same shape, prefiltered
    as `prefilter` says (PREFILTERS). threads 0: as many as OIDN picks. Raises DenoiseError when OIDN
    is missing or fails, ValueError for a prefilter it does not know."""
    if prefilter not in PREFILTERS:
        raise ValueError(f"denoise: prefilter {prefilter!r} is not one of {', '.join(PREFILTERS)}")
    library = _load()
    if library is None:
        raise DenoiseError(_reason)
    color = _rgb("color", color, np.shape(color)[:2] + (3,))
    shape = color.shape
    guides = {}
    if albedo is not None:
        guides["albedo"] = _rgb("albedo", albedo, shape)
        if normal is not None:
            guides["normal"] = _rgb("normal", normal, shape)
    device = library.oidnNewDevice(_DEVICE_TYPE_CPU)
    if not device:
        raise DenoiseError("OpenImageDenoise could not create a CPU device")
    try:
        if threads > 0:
            library.oidnSetDeviceInt(device, b"numThreads", int(threads))
        library.oidnCommitDevice(device)
        _check(library, device)
        if prefilter == 'ACCURATE':  # each guide through the filter on its own (OIDN's prefiltering)
            guides = {name: _run_filter(library, device, {name: image}) for name, image in guides.items()}
        return _run_filter(library, device, {"color": color, **guides},
                           clean_guides=bool(guides) and prefilter != 'FAST')
    finally:
        library.oidnReleaseDevice(device)


def _run_filter(library, device, inputs, clean_guides=False):
    """One "RT" filter over `inputs` ({OIDN image name: (h, w, 3) float32}): its output. With a colour
    it filters that (HDR); with a single guide alone it denoises the guide."""
    some_input = next(iter(inputs.values()))
    height, width = some_input.shape[:2]
    output = np.zeros(some_input.shape, dtype=np.float32)
    denoiser = library.oidnNewFilter(device, b"RT")
    _check(library, device)
    try:
        for name, image in list(inputs.items()) + [("output", output)]:
            library.oidnSetSharedFilterImage(denoiser, name.encode(), image.ctypes.data, _FORMAT_FLOAT3,
                                             width, height, 0, 0, 0)
        if "color" in inputs:
            library.oidnSetFilterBool(denoiser, b"hdr", True)
        if clean_guides:
            library.oidnSetFilterBool(denoiser, b"cleanAux", True)
        library.oidnCommitFilter(denoiser)
        _check(library, device)
        library.oidnExecuteFilter(denoiser)
        _check(library, device)
    finally:
        library.oidnReleaseFilter(denoiser)
    return output


def _check(library, device):
    message = ctypes.c_char_p()
    code = library.oidnGetDeviceError(device, ctypes.byref(message))
    if code != _ERROR_NONE:
        text = message.value.decode(errors="replace") if message.value else f"error {code}"
        raise DenoiseError(f"OpenImageDenoise failed: {text}")
