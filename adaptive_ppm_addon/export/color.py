"""Colour helpers of the exporter: blackbody colour, luminance, image averages (pixels read by image.py)."""
import numpy as np

# Rec.709 / sRGB primaries, linear: luminance weights and the XYZ -> RGB matrix.
LUMINANCE_WEIGHTS = np.array([0.2126, 0.7152, 0.0722])
_XYZ_TO_REC709 = np.array([
    [3.2404542, -1.5371385, -0.4985314],
    [-0.9692660, 1.8760108, 0.0415560],
    [0.0556434, -0.2040259, 1.0572252],
])


def luminance(rgb):
    return float(np.dot(LUMINANCE_WEIGHTS, np.asarray(rgb, dtype=np.float64)[:3]))


def _piecewise_gaussian(wavelength, mean, sigma_below, sigma_above):
    sigma = np.where(wavelength < mean, sigma_below, sigma_above)
    return np.exp(-0.5 * ((wavelength - mean) / sigma) ** 2)


def _cie_1931(wavelength):
    """CIE 1931 2-degree colour matching functions, the multi-lobe Gaussian fit of
    Wyman, Sloan and Shirley (JCGT 2013); within about 1% of the tables."""
    g = _piecewise_gaussian
    x = (1.056 * g(wavelength, 599.8, 37.9, 31.0) + 0.362 * g(wavelength, 442.0, 16.0, 26.7)
         - 0.065 * g(wavelength, 501.1, 20.4, 26.2))
    y = 0.821 * g(wavelength, 568.8, 46.9, 40.5) + 0.286 * g(wavelength, 530.9, 16.3, 31.1)
    z = 1.217 * g(wavelength, 437.0, 11.8, 36.0) + 0.681 * g(wavelength, 459.0, 26.0, 13.8)
    return x, y, z


_WAVELENGTHS_NM = np.arange(360.0, 831.0, 1.0)
_CMF = _cie_1931(_WAVELENGTHS_NM)


def blackbody_color(temperature_kelvin):
    """Linear Rec.709 colour of a black body, scaled to luminance 1 (as Blender's
    Blackbody node and light temperature are).

    Approximation: Planck's law integrated against the fitted CIE 1931 curves,
    converted to Rec.709 and negative channels clipped to 0 (Blender clips
    too, below about 1900 K blue is 0). Agrees with Blender's
    `Light.temperature_color` within 3% per channel from 2000 K to 12000 K
    and 6% at 1500 K (tests/blender/test_export_scene.py checks it).
    """
    # Blender clamps the temperature to the range of its own table.
    t = min(max(float(temperature_kelvin), 800.0), 12000.0)
    wavelength_m = _WAVELENGTHS_NM * 1e-9
    # Planck: spectral radiance up to a constant factor; the constant cancels in the normalisation.
    with np.errstate(over='ignore'):
        spectrum = 1.0 / (wavelength_m ** 5 * np.expm1(1.4387769e-2 / (wavelength_m * t)))
    xyz = np.array([np.sum(spectrum * curve) for curve in _CMF])
    rgb = np.maximum(_XYZ_TO_REC709 @ xyz, 0.0)
    return rgb / max(luminance(rgb), 1e-30)


def image_average(image, latitude_weighted=False):
    """Mean linear RGB of an image datablock, or None if it has no pixels.

    latitude_weighted: the image is an equirectangular environment, so rows are
    weighted by the solid angle they cover (cos of latitude).
    """
    from .image import read_image
    pixels = read_image(image)
    if pixels.missing:
        return None
    return pixels.average(latitude_weighted)
