"""Type stubs of the native engine (adaptive_ppm_native._core).

All arrays are numpy arrays; shapes are given in the docstrings. Light, camera
and material parameters are in Blender's terms (see shared BLENDER-CONVENTIONS):
the engine applies the conventions, so an exporter only reads fields.
"""
from typing import Optional
import numpy as np
from numpy.typing import NDArray

# Material kinds (a material record's one-lobe kind).
DIFFUSE: int  # Lambert, f = color / pi
MIRROR: int   # ideal mirror tinted by color
GLASS: int    # smooth dielectric with Fresnel, tinted by color
GLOSSY: int
METAL: int    # F82-tint conductor, F0 = colour

# Lobe kinds (a lobe record's kind) and its codes by name.
LOBE_DIFFUSE: int
LOBE_GLOSSY: int
LOBE_METAL: int
LOBE_SPECULAR: int
LOBE_GLASS: int
MAX_LOBES: int              # lobes per material
OBJECT_ATTRIBUTES: int      # slots of the Object, Instancer and View Layer attributes a scene's programs read
LOBE_TEXTURED: dict[str, int]  # NONE, COLOR, COLOR_SQRT, COLOR_AND_TINT: colours from the colour texture
LOBE_MIX: dict[str, int]       # NONE, FACTOR, ONE_MINUS_FACTOR: weight times t or 1 - t of the mix texture
# Ray kinds (bits of a material record's visibility: Blender's Object > Visibility). Rays after a bounce take
# the kind of the lobe they left by. Photons meet every surface any ray sees (their first flight passes those
# hidden from shadow rays), and the surface a photon left must be seen by the receiving lobe's kind.
RAY_CAMERA: int
RAY_DIFFUSE: int
RAY_GLOSSY: int
RAY_TRANSMISSION: int
RAY_SHADOW: int

# Light kinds and area light shapes (a light record's kind, area_shape).
POINT: int
SPOT: int
AREA: int
SUN: int
SQUARE: int
RECTANGLE: int
DISK: int
ELLIPSE: int

# Image Texture node settings (a texture record's interpolation, extension).
CLOSEST: int
LINEAR: int
CUBIC: int    # Cycles' cubic B-spline
REPEAT: int
EXTEND: int
CLIP: int     # black outside [0, 1]^2

# Every record kind's layout, declared once in scene_records.h: kind -> {"itemsize", "table",
# "fields": [(name, 'f' | 'i', shape, offset, rule, meaning)], "default": the bytes of a default
# record}. The package builds its dtypes from it (records(), record_dtype(), record_fields()).
RECORD_LAYOUTS: dict[str, dict]

# Shader-node programs: {op name: its number} for the node records' `op`, {op name: [Blender's
# identifiers of its modes, in the order of the records' `mode`]}, and the longest program.
NODE_OPS: dict[str, int]
NODE_MODES: dict[str, list[str]]
MAX_PROGRAM_NODES: int
NOISE_COLOR: int  # added to a NOISE node's mode: it gives the Color output (else Fac)
VORONOI_LEGACY_HASH: int  # added to a VORONOI node's mode: Blender 4.5 and earlier's cell hashes
NODE_INPUTS: int  # inputs of a node record
BUMP_STEPS: int  # a COORDINATE node's parameter 0 below this: the point (0) or a Bump's step from it (1, 2)
NODE_SETTINGS: dict[str, dict[str, list[str]]]  # op -> Blender property -> its identifiers, numbered as parameters

class Scene:
    """A validated scene with its Embree acceleration structure.

    Geometry is arrays; materials, lobes, lights, textures, images and the world are records (the
    package's records(kind, rows), viewed as uint8 bytes here). Raises ValueError naming the array or
    "<table>.<field>" and the first bad index: NaN or infinite values, indices out of range, values
    outside a field's rule, wrong shapes. Zero-area triangles are dropped and counted.
    """
    def __init__(
        self,
        *,
        positions: NDArray[np.float32],          # (n, 3) world space
        triangles: NDArray[np.uint32],           # (m, 3) vertex indices
        triangle_material: NDArray[np.uint32],   # (m,) index into the materials
        corner_normals: Optional[NDArray[np.float32]],  # (m, 3, 3) shading normals per corner
        corner_uvs: Optional[NDArray[np.float32]],      # (m, 3, 2) active render UV map per corner, default (0, 0)
        materials: NDArray[np.uint8],            # material records
        lobes: Optional[NDArray[np.uint8]],      # lobe records; None: each material's one-lobe fields
        lights: NDArray[np.uint8],               # light records
        textures: NDArray[np.uint8],             # texture records
        images: NDArray[np.uint8],               # image records
        image_pixels: NDArray[np.float32],       # (p, 3) every image's pixels in turn, row 0 at the bottom
        world: NDArray[np.uint8],                # one world record
        triangle_object: Optional[NDArray[np.uint32]],  # (m,) index into the objects; None: all object 0
        objects: Optional[NDArray[np.uint8]],    # object records
        nodes: NDArray[np.uint8],                # node records: the textures' shader-node programs
        corner_tangents: Optional[NDArray[np.float32]],  # (m, 3, 4) render UV map's tangent and sign per corner
        corner_colors: Optional[NDArray[np.float32]],    # (m, 3, 4) a color attribute's RGBA per corner
    ) -> None: ...
    @property
    def triangle_count(self) -> int: ...
    @property
    def dropped_triangles(self) -> int: ...  # zero-area triangles removed
    @property
    def light_count(self) -> int: ...        # emitters: lights + emissive triangles + world (if non-black)
    @property
    def has_light(self) -> bool: ...         # some emitter has power
    @property
    def total_power(self) -> float: ...     # luminance of the power the emitters send into the scene, W
    @property
    def texture_bytes(self) -> int: ...     # memory of the images, each once
    def intersect(self, origins: NDArray[np.float32], directions: NDArray[np.float32]) -> tuple[NDArray[np.float32], NDArray[np.int64]]:
        """Closest hits of rays (n,3),(n,3): distances (inf for a miss) and original triangle indices (-1)."""

# The camera record's codes by name.
CAMERA_PROJECTIONS: dict[str, int]  # PERSPECTIVE, ORTHOGRAPHIC
CAMERA_SENSOR_FITS: dict[str, int]  # AUTO, HORIZONTAL, VERTICAL

class Camera:
    """Blender's camera model, from one camera record (the package's Camera takes its fields as keywords:
    matrix_world, resolution, projection, lens, sensor_width, sensor_height, sensor_fit, ortho_scale,
    shift_x, shift_y, clip_start, clip_end, pixel_aspect, crop, aperture_radius, focus_distance)."""
    def __init__(self, record: NDArray[np.uint8]) -> None: ...
    @property
    def width(self) -> int: ...   # of the rendered region (crop)
    @property
    def height(self) -> int: ...
    def generate_rays(self, u: NDArray[np.float32], v: NDArray[np.float32]) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """Ray origins and unit directions for film positions u, v in pixels of the full frame (row 0 = top), pinhole centre of lens."""

class Settings:
    """Render settings; construct with keywords, e.g. Settings(beta=5.6, photons_per_pass=100000).
    An unknown keyword raises AttributeError; bad values raise ValueError when a Renderer is made."""
    def __init__(self, **kwargs) -> None: ...
    def validate(self) -> None: ...
    photons_per_pass: int        # 100000
    alpha_mode: str              # "ADAPTIVE" (per-pixel alpha from beta) or "FIXED" (alpha)
    beta: float                  # 5.6; 0 = standard PPM with alpha 0.5
    alpha: float                 # 0.6666667, used when alpha_mode == "FIXED"
    alpha_min: float             # 0.5, clamp of the adaptive alpha
    alpha_max: float             # 0.95
    gradient_scale: str          # "RELATIVE" (beta (s / mu - 1), scale-free), "PAPER" (beta (s - mu),
                                 # s = |grad L| / L in 1/length) or "DIMENSIONLESS" (beta (s R - mu))
    gradient_sigmas: float       # 2; the adaptive rule uses only the part of |grad L| above this many
                                 # standard errors of its own estimate (0: the raw s)
    kernel: str                  # "EPANECHNIKOV" or "BIWEIGHT"
    direct_light: str            # "SAMPLED" (a light sample and shadow ray per pixel and pass; photons for
                                 # indirect light and caustics) or "PHOTONS" (all light from photons)
    indirect_light: str          # "PHOTONS" (visible points gather every photon) or "FINAL_GATHER" (with
                                 # "SAMPLED": one BSDF ray per visible point, read where it lands; the
                                 # visible point gathers only caustic photons)
    initial_radius: float        # 0 = automatic from the pixel footprint; > 0 world units
    initial_radius_pixels: float # 2.0, footprint multiple for the automatic radius
    max_bounces: int             # 12, camera path (mirror/glass) and photon path depth
    glossy_gather_roughness: float  # 0.5: camera paths continue through sharper glossy lobes, gather on rougher
    seed: int                    # 0
    threads: int                 # 0 = all cores
    transparent_background: bool # False; True: background alpha 0 (film_transparent)
    tile_stop_threshold: float   # 0 (off); > 0: from pass 16, 16x16 tiles stop by the plan of least cost that brings the image's relative error to this (error_estimate.h)
    error_estimate: bool         # False: keep the error estimate's per-pixel sums (72 bytes a pixel): error_estimate(), the error maps and tile_stop_threshold need them
    prompt_cancel: bool          # False: keep each pass's sums per pixel (60 bytes) so that cancel() stops even a pass's sweep at once (the viewport sets it)

class Renderer:
    """Progressive photon mapping with per-pixel statistics (SPPM).

    run_pass() may run in a worker thread; while it runs, only cancel(), resume(), finish_pass()
    and the passes property may be used from other threads (image(), the maps and stats() read the
    state that the pass writes)."""
    def __init__(self, scene: Scene, camera: Camera, settings: Settings) -> None: ...
    def run_pass(self) -> bool:
        """One camera pass + photon pass + statistics update. Releases the GIL.
        Returns False if cancel() stopped it (the pass is then discarded)."""
    def cancel(self) -> None:
        """Thread-safe and sticky: a running run_pass() returns False at once, and so does every later
        one until resume(). A pass of one photon batch (PHOTON_BATCH) whose sweep over the tiles has
        begun updates the pixels as it goes: it runs to its end and is kept, unless
        Settings.prompt_cancel."""
    def resume(self) -> None:
        """Undoes cancel()."""
    def finish_pass(self) -> None:
        """Thread-safe: the running pass (or, if none runs, the next one) ends at its next batch of
        2**18 photons, after at least one batch, and is kept (run_pass() returns True). photons_emitted
        counts only the photons traced, so the image keeps its normalisation. Cleared when that pass ends."""
    @property
    def width(self) -> int: ...
    @property
    def height(self) -> int: ...
    @property
    def passes(self) -> int: ...
    @property
    def settings(self) -> Settings: ...  # a copy of the settings it renders with
    def image(self, out: NDArray[np.float32], bottom_up: bool = False) -> None:
        """RGBA (height, width, 4) float32, premultiplied, scene-linear; row 0 = top unless bottom_up."""
    def denoising_features(self, albedo: NDArray[np.float32], normal: NDArray[np.float32], samples: int = 16,
                           bottom_up: bool = False, varying_samples: int = 0) -> None:
        """The denoiser's guides, (height, width, 3) float32 each, as Cycles' Denoising Albedo and Denoising
        Normal (camera space: x right, y up, z along the view): the first surface that is not mirror-like,
        through mirrors and glass, from `samples` camera paths per pixel of their own, or `varying_samples`
        (if more) in the pixels where those paths' features spread by more than 0.02: edges, glass (GIL released)."""
    def data_passes(self, samples: int = 16, bottom_up: bool = False, alpha_threshold: float = 0.5,
                    mist_start: float = 5.0, mist_depth: float = 25.0, mist_falloff: float = 2.0,
                    depth: Optional[NDArray[np.float32]] = None, position: Optional[NDArray[np.float32]] = None,
                    normal: Optional[NDArray[np.float32]] = None, object_index: Optional[NDArray[np.float32]] = None,
                    material_index: Optional[NDArray[np.float32]] = None, mist: Optional[NDArray[np.float32]] = None,
                    emission: Optional[NDArray[np.float32]] = None,
                    environment: Optional[NDArray[np.float32]] = None, cryptomatte_levels: int = 6,
                    cryptomatte_object: Optional[NDArray[np.float32]] = None,
                    cryptomatte_material: Optional[NDArray[np.float32]] = None,
                    cryptomatte_asset: Optional[NDArray[np.float32]] = None) -> None:
        """Blender's data passes, Emission, Environment and Cryptomatte as Cycles writes them, into the
        arrays given: (h, w) depth, object_index, material_index, mist; (h, w, 3) position, normal (world
        space), emission, environment; (h, w, 2 * cryptomatte_levels) each Cryptomatte layer, (id,
        coverage) pairs by coverage, most first (the records' cryptomatte ids). Straight through transparency, from `samples` camera paths per pixel;
        depth, position and the indices are the first path's (GIL released)."""
    def alpha(self, out: NDArray[np.float32], bottom_up: bool = False) -> None: ...         # (h, w) last alpha per pixel
    def radius(self, out: NDArray[np.float32], bottom_up: bool = False) -> None: ...        # (h, w) current radius
    def s(self, out: NDArray[np.float32], bottom_up: bool = False) -> None: ...             # (h, w) relative gradient (as used for alpha)
    def photon_count(self, out: NDArray[np.float32], bottom_up: bool = False) -> None: ...  # (h, w) accumulated N
    def error(self, out: NDArray[np.float32], bottom_up: bool = False) -> None: ...         # (h, w) estimated RMSE (luminance)
    def bias(self, out: NDArray[np.float32], bottom_up: bool = False) -> None: ...          # (h, w) estimated kernel bias, signed
    def error_variance(self, out: NDArray[np.float32], bottom_up: bool = False) -> None: ...  # (h, w) the error's variance part
    def bias_variance(self, out: NDArray[np.float32], bottom_up: bool = False) -> None: ...   # (h, w) the bias estimate's own variance
    def error_estimate(self) -> dict:
        """The image's estimated error (error_estimate.h) over the pixels that receive light (a visible
        point in some pass, luminance above 0): relative (rmse / mean_luminance, what Noise Threshold
        compares), rmse, mean_luminance, variance_share (of the mean MSE, the variance's part), pixels,
        estimated (False before pass 2: each pixel's error is then its value itself).
        ValueError with Settings(error_estimate=False), as the four error maps above."""
    def stats(self) -> dict:
        """passes, photons_per_pass, photons_emitted, photons_last_pass (traced in the last pass: photons_per_pass,
        fewer if finish_pass() ended it, 0 with Max Bounces 0 and sampled direct light, or a 64th of it
        while probing), probing (the last pass was a probe: 2 passes or more, and no photon of the render
        gathered by a visible point yet), mu, mean_alpha, pixels_updated (last pass),
        camera_rays, shadow_rays, photon_segments, photons_deposited (last pass), photons_used (emitted photons
        with a deposit a visible point gathered), photon_use (their fraction), photons_per_emitter and
        photons_used_per_emitter (uint64 arrays, all passes), seconds and last_pass_seconds
        (dicts: 'camera', 'direct', 'final_gather', 'coverage', 'photons', 'grid', 'gather', 'update', 'total'),
        final_gather_rays (all passes), final_gather_radius (the last pass's), state_bytes, state_bytes_per_pixel,
        texture_bytes (the scene's images, float RGB, each image once),
        tiles, tiles_lit, tiles_stopped and tiles_planned_passes (with tile_stop_threshold, from pass
        16: the 16x16 tiles of the crop window, those with pixels that receive light, those stopped,
        unlit ones included once every lit one has, so that tiles_stopped == tiles means passes change
        nothing; and the pass the plan ends at, 0 for none), has_light, warnings (list of str)."""

# Photons are traced and gathered in batches of at most this many. A pass of one batch updates each
# tile's pixels as soon as the tile has gathered it (and is no longer cancelled once its photons are
# traced); a pass of several, or any pass with Settings.prompt_cancel, keeps its sums per pixel until
# its last batch.
PHOTON_BATCH: int
# The passes a Renderer can hold (float32 counts are exact up to 2^24): run_pass() raises past it.
MAX_PASSES: int

def state_bytes_per_pixel(settings: Settings = ...) -> int:
    """Bytes a Renderer of these settings holds per pixel of its crop window (PixelStatistics, 64; with
    error_estimate the error estimate's sums; with photons_per_pass above PHOTON_BATCH or prompt_cancel
    the pass's PassSums), as its stats()['state_bytes_per_pixel'] says: the add-on's memory check reads
    it before allocating."""

def tile_buffer_bytes(width: int, height: int, settings: Settings = ...) -> int:
    """Bytes of one thread's tile buffer for an image of width x height: a pass's visible points (and
    final-gather points), and their sums unless the pass keeps them per pixel (several batches,
    prompt_cancel), live there a few rows at a time (counted in stats()['state_bytes'])."""

# ---------------------------------------------------------------- testing
# The submodule _core.testing (adaptive_ppm_native.testing re-exports it): entry points for the
# engine's tests only, on the same code as renders. Written here as module-level functions.

def light_tree_depth(scene: Scene) -> int: ...  # levels of the light tree from its root to its deepest leaf

def sample_photons(scene: Scene, count: int, seed: int = 0) -> dict[str, NDArray]:
    """Emits `count` photons as the photon pass does: 'origin' (n,3), 'direction' (n,3),
    'power' (n,3) (power of one photon, W, before division by the number emitted),
    'source' (n,) index of the emitter (lights first in input order, then emissive triangles, then world)."""
def sample_light(scene: Scene, emitter: int, point: tuple[float, float, float], normal: tuple[float, float, float],
                 count: int, seed: int = 0) -> dict[str, NDArray]:
    """Samples emitter (same indexing as sample_photons' 'source') from a receiver at `point` with unit
    `normal`, as the direct-light step does: 'direction' (n,3) towards the light, 'distance' (n,)
    (inf for sun and world), 'irradiance' (n,3) = Li cos / pdf (0 where the light does not reach the
    receiver's side; no shadow test), 'pdf' (n,) solid-angle density (0 for a point or a parallel sun)."""
def world_radiance(scene: Scene, directions: NDArray[np.float32]) -> NDArray[np.float32]:
    """The background's radiance (n,3) towards each direction (n,3), as rays that leave the scene see it."""
def world_map_cells(scene: Scene) -> tuple[int, int]:
    """(rows, columns) of the Environment Texture's sampling cells: rows over the polar angle from +Z,
    columns over the azimuth from +X. ValueError without an Environment Texture (as the next two)."""
def world_map_sample(scene: Scene, count: int, seed: int = 0) -> dict[str, NDArray]:
    """Directions drawn by the world map's density: 'direction' (n,3), 'pdf' (n,) solid-angle density."""
def world_map_pdf(scene: Scene, directions: NDArray[np.float32]) -> NDArray[np.float32]:
    """The world map's solid-angle density at each direction (n,3)."""
def choose_lights(scene: Scene, point: tuple[float, float, float], normal: tuple[float, float, float], count: int,
                  seed: int = 0) -> tuple[NDArray[np.int64], NDArray[np.float32]]:
    """The light tree's choices of an emitter for a receiver, as the direct-light step makes them:
    emitter indices (-1 where the choice found none that can light it) and each choice's probability."""
def light_probabilities(scene: Scene, point: tuple[float, float, float],
                        normal: tuple[float, float, float]) -> NDArray[np.float32]:
    """The probability of each emitter in the light tree's choice for a receiver (sums to at most 1)."""

def estimate_gradient(offsets: NDArray[np.float64], weights: NDArray[np.float64], radius: float,
                      kernel: str = "EPANECHNIKOV") -> tuple[float, NDArray[np.float64]]:
    """The engine's kernel estimator on a synthetic photon set: offsets (n,2) photon minus point in the
    tangent plane, weights (n,). Returns (density, gradient (2,)) = (sum w K, sum w grad K)."""

def sample_cosine_hemisphere(count: int, seed: int = 0) -> NDArray[np.float64]:
    """Directions (n,3) about +Z as the diffuse BSDF samples them."""

def sample_glass(cos_theta: float, ior: float, count: int, seed: int = 0) -> NDArray[np.bool_]:
    """For an incoming direction at cos_theta (>0: from outside), True where the glass sampler chose reflection."""

def fresnel_dielectric(cos_theta: float, ior: float) -> float:
    """Unpolarized Fresnel reflectance."""

def sample_camera_points(count: int, seed: int = 0) -> NDArray[np.float64]:
    """(count, 5): the first point of samples 0 .. count-1 of one sequence, as a pixel's passes draw it: the camera
    ray's jitter (x, y) and the first light sample where it lands (point u, v; emitter choice w)."""

def sample_triples(count: int, seed: int = 0) -> NDArray[np.float64]:
    """(count, 3): the first stratified triple (u, v, w) of samples 0 .. count-1 of one sequence, as a light sample
    draws its emitter choice (w) and its point on the emitter (u, v)."""

def bsdf_evaluate(lobes: NDArray[np.uint8], wo: NDArray[np.float32], wi: NDArray[np.float32], photon: bool = False,
                  inside: bool = False) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """One material's BSDF (its lobe records, built as a scene builds them) about +Z for rows of (wo, wi), both
    away from the surface (wi below for refraction): f (n,3) without the cosine, and the pdf of sampling wi
    from wo (photon: of wo from wi, in flux). inside: the +Z side is a closed mesh's inside."""

def bsdf_sample(lobes: NDArray[np.uint8], from_direction: tuple[float, float, float], count: int, seed: int = 0,
                photon: bool = False, inside: bool = False
                ) -> tuple[NDArray[np.float32], NDArray[np.float32], NDArray[np.float32]]:
    """count samples from from_direction: (directions (n,3), weights f |cos| / pdf (n,3), pdfs (n,), 0 for a
    delta lobe's)."""

# In adaptive_ppm_native.testing only (Python, on bsdf_evaluate and bsdf_sample):
def glossy_evaluate(wo: NDArray[np.float32], wi: NDArray[np.float32], roughness: float,
                    color: tuple[float, float, float], f82_tint: Optional[tuple[float, float, float]] = None
                    ) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """The Glossy BSDF about +Z for rows of (wo, wi), both away from the surface: (f (n,3) without the
    cosine, pdf (n,) of sampling wi given wo)."""

def glossy_sample(wo: tuple[float, float, float], roughness: float, color: tuple[float, float, float], count: int,
                  seed: int = 0, photon: bool = False, f82_tint: Optional[tuple[float, float, float]] = None) -> tuple[NDArray[np.float32], NDArray[np.float32], NDArray[np.float32]]:
    """count samples of wi given wo: (directions (n,3), weights f cos / pdf (n,3), pdfs (n,)). photon=True reads
    the energy compensation at the sampled direction (photons travel the other way). f82_tint: the Principled
    metallic's F82-tint Fresnel with F0 = color instead of the constant colour."""

def encode_decode_direction(d: NDArray[np.float32]) -> NDArray[np.float32]:
    """Unit directions (n,3) after the photon's 32-bit direction encoding and back."""

def object_random_id(name: str) -> int:
    """Cycles' random id of an object that is not an instance (Object Info's Random), from its name."""
