"""Settings of the Adaptive PPM engine: `scene.adaptive_ppm` and `view_layer.adaptive_ppm`.

`scene.adaptive_ppm` is the scripting API (like `scene.cycles`): the names
below stay stable. Each tooltip says what the setting trades.
"""
import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, PointerProperty


class AdaptivePPMSceneSettings(bpy.types.PropertyGroup):
    # -- Sampling -------------------------------------------------------------
    beta: FloatProperty(
        name="Beta",
        description=(
            "Higher: smoother flat regions (less splotchy noise), while shadow edges, corners and caustics "
            "keep their detail sharp. 0: standard progressive photon mapping, every pixel alike. Flat "
            "regions are as smooth as they get near 3 (Alpha Max); higher values only sharpen the detail"
        ),
        default=5.6, min=0.0, soft_max=10.0, precision=3,
    )
    alpha_mode: EnumProperty(
        name="Radius Reduction",
        description="How each pixel's gather radius shrinks from pass to pass (the paper's alpha)",
        items=(
            ('ADAPTIVE', "Adaptive", "Per-pixel alpha from the relative radiance gradient and Beta "
             "(Fu and Jensen)"),
            ('FIXED', "Fixed", "One alpha for every pixel (standard progressive photon mapping)"),
        ),
        default='ADAPTIVE',
    )
    alpha: FloatProperty(
        name="Alpha",
        description=(
            "Fraction of new photons kept per pass (the radius reduction of standard progressive photon "
            "mapping). Near 1: radius shrinks slowly (smooth, "
            "biased longer); near 0: shrinks fast (sharp, noisy). 2/3 minimises the error "
            "asymptotically"
        ),
        default=2.0 / 3.0, min=0.01, max=0.99, precision=3,
    )
    alpha_min: FloatProperty(
        name="Alpha Min",
        description="Lower clamp of the adaptive alpha: lower lets detail pixels sharpen faster, "
                    "but their noise falls more slowly",
        default=0.5, min=0.001, max=0.999, precision=3,
    )
    alpha_max: FloatProperty(
        name="Alpha Max",
        description="Upper clamp of the adaptive alpha: higher keeps flat regions smoother, "
                    "but their bias falls more slowly",
        default=0.95, min=0.001, max=0.999, precision=3,
    )
    photons_per_pass: IntProperty(
        name="Photons per Pass",
        description="Photons emitted in each pass (a 64th while none has lit what the camera sees). More: "
                    "fewer, longer passes and less noise per pass; fewer: the image refreshes more often",
        default=100000, min=1, soft_max=10000000,
    )
    passes: IntProperty(
        name="Passes",
        description="Number of passes to render (0 = until the time limit or the noise threshold)",
        default=64, min=0, soft_max=100000,
    )
    time_limit: FloatProperty(
        name="Time Limit",
        description="Stop after this many seconds (0 = no limit). With Passes also set, "
                    "whichever comes first stops the render",
        default=0.0, min=0.0, subtype='TIME_ABSOLUTE', unit='TIME_ABSOLUTE',
    )
    noise_threshold: FloatProperty(
        name="Noise Threshold",
        description="Stop once the image's estimated relative error (noise and blur, over the lit pixels) "
                    "is below this (0 = off). Passes and Time Limit still stop the render if they come first",
        default=0.0, min=0.0, max=1.0, soft_max=0.1, precision=4, step=0.1,
    )
    use_denoising: BoolProperty(
        name="Denoise",
        description="Denoise the final image with OpenImageDenoise, guided by the Denoising Albedo and Normal "
                    "(as Cycles does). The image shown while rendering is not denoised",
        default=False,
    )
    denoising_prefilter: EnumProperty(
        name="Prefilter",
        description="How the denoiser treats the Denoising Albedo and Normal it is guided by (as Cycles' "
                    "Prefilter)",
        items=(
            ('NONE', "None", "No prefiltering: the denoising albedo and normal are taken as noise-free. "
             "Keeps the most detail; noise in them stays in the image"),
            ('FAST', "Fast", "The denoising albedo and normal may be noisy and are not prefiltered. "
             "Blurrier, and smoother where the image's noise comes from photons"),
            ('ACCURATE', "Accurate", "The denoising albedo and normal are prefiltered first. More detail "
             "than Fast where the light is direct or glossy, or with Indirect Light Final Gather"),
        ),
        # Fast, unlike Cycles' Accurate: measured better where photons carry the light
        # (docs/denoised.md, "Prefilter"), and what every render denoised before this setting had.
        default='FAST',
    )
    # -- Viewport (Rendered shading) -------------------------------------------
    viewport_passes: IntProperty(
        name="Viewport Passes",
        description="Passes the Rendered viewport refines its image for, after each change "
                    "(0 = until the view or the scene changes)",
        default=1024, min=0, soft_max=100000,
    )
    viewport_photons_per_pass: IntProperty(
        name="Viewport Photons",
        description="Photons per pass in the Rendered viewport. Fewer: the first image comes sooner "
                    "and refreshes more often; more: less noise per refresh",
        default=20000, min=1, soft_max=1000000,
    )
    # -- Radius ---------------------------------------------------------------
    initial_radius_mode: EnumProperty(
        name="Initial Radius",
        items=(
            ('AUTO', "Automatic", "From each pixel's footprint at its first visible point"),
            ('WORLD', "World", "One radius in scene units for every pixel"),
        ),
        default='AUTO',
    )
    initial_radius: FloatProperty(
        name="Radius",
        description="Initial gather radius in scene units. Larger: smoother early passes and more bias; "
                    "smaller: noisy early passes",
        default=0.05, min=1e-9, soft_max=10.0, subtype='DISTANCE', unit='LENGTH', precision=4,
    )
    initial_radius_pixels: FloatProperty(
        name="Footprint",
        description="Automatic initial radius as a multiple of the pixel footprint. Larger: smoother "
                    "early passes and more bias",
        default=2.0, min=0.01, soft_max=50.0,
    )
    # -- Advanced -------------------------------------------------------------
    max_bounces: IntProperty(
        name="Max Bounces",
        description="Depth limit of camera paths (mirror, glass) and photon paths. More: correct deep "
                    "caustics and inter-reflection at more cost per pass; 0: direct light only",
        default=12, min=0, max=1024,
    )
    kernel: EnumProperty(
        name="Kernel",
        description="Density estimation kernel",
        items=(
            ('EPANECHNIKOV', "Epanechnikov", "Lowest variance of the radiance for a given radius"),
            ('BIWEIGHT', "Biweight", "Smoother falloff; a less noisy gradient, slightly more noise"),
        ),
        default='EPANECHNIKOV',
    )
    direct_light: EnumProperty(
        name="Direct Light",
        description="How light that arrives straight from a light source is computed",
        items=(
            ('SAMPLED', "Sampled", "A light sample and a shadow ray per pixel and pass; photons carry "
             "the indirect light and caustics"),
            ('PHOTONS', "Photons", "All light from photons: the paper's pure photon mapping"),
        ),
        default='SAMPLED',
    )
    indirect_light: EnumProperty(
        name="Indirect Light",
        description="How light that has bounced at least once is computed (with Direct Light Sampled)",
        items=(
            ('PHOTONS', "Photons", "Each pixel gathers the photons around the point it sees: smooth, "
             "blotchy noise that the adaptive alpha acts on"),
            ('FINAL_GATHER', "Final Gather", "Each pixel sends one ray per pass and reads the photons "
             "where it lands; caustics still from the photons around the pixel. Fine-grained noise, "
             "which Denoise removes"),
        ),
        default='PHOTONS',
    )
    gradient_scale: EnumProperty(
        name="Gradient",
        description="How the relative gradient s = |grad L| / L is compared with mu, its 90th percentile",
        items=(
            ('RELATIVE', "Relative", "Beta (s / mu - 1): no unit, so Beta means the same in a scene "
             "modelled in millimetres, metres or kilometres"),
            ('PAPER', "Paper", "Beta (s - mu), the paper's literal formula (with Gradient Noise 0): s is "
             "in 1/length, so the effect of Beta depends on the unit the scene is modelled in"),
            ('DIMENSIONLESS', "Radius", "Beta (s R - mu), s times the pixel's radius: scale-free, but "
             "its spread follows the radius"),
        ),
        default='RELATIVE',
    )
    gradient_sigmas: FloatProperty(
        name="Gradient Noise",
        description="How many standard errors of its own noise a pixel's gradient must exceed before "
                    "it counts as detail: higher keeps noisy flat regions smooth (Alpha Max), 0 trusts "
                    "the raw gradient",
        default=2.0, min=0.0, soft_max=5.0, precision=2,
    )
    seed: IntProperty(
        name="Seed",
        description="Seed of the photon and camera sequences; the same seed gives the same image "
                    "for any number of threads",
        default=0, min=0,
    )
    threads: IntProperty(
        name="Threads",
        description="Render threads (0 = all cores)",
        default=0, min=0, max=1024,
    )
    refresh_interval: FloatProperty(
        name="Refresh Interval",
        description=(
            "Least time between image updates while rendering. 0 = after every pass, as long as "
            "updating stays under 5% of render time (very short passes are then grouped)"
        ),
        default=0.0, min=0.0, soft_max=60.0, subtype='TIME_ABSOLUTE', unit='TIME_ABSOLUTE',
    )


class AdaptivePPMViewLayerSettings(bpy.types.PropertyGroup):
    """Which per-pixel maps of the engine become render passes."""
    use_pass_alpha: BoolProperty(
        name="Adaptive Alpha", default=False,
        description="The last alpha of each pixel (how fast its radius shrinks)")
    use_pass_radius: BoolProperty(
        name="Radius", default=False, description="Each pixel's current gather radius, scene units")
    use_pass_gradient: BoolProperty(
        name="Relative Gradient", default=False,
        description="The relative radiance gradient s that drives the adaptive alpha")
    use_pass_photon_count: BoolProperty(
        name="Photon Count", default=False, description="Each pixel's accumulated photon count N")
    use_pass_error: BoolProperty(
        name="Error", default=False,
        description="Each pixel's estimated error (RMSE of its luminance, noise and blur), what Noise Threshold reads")
    use_pass_denoising_data: BoolProperty(
        name="Denoising Data", default=False,
        description="Denoising Albedo and Denoising Normal, named as in Cycles, for the compositor's Denoise node; "
                    "with Denoise on, also the Noisy Image (the image before denoising)")


classes = (AdaptivePPMSceneSettings, AdaptivePPMViewLayerSettings)


# The pointers are added after the classes are registered, not from a register()
# classmethod of the class: bpy 4.2 crashes at exit after the latter.
def add_pointers():
    bpy.types.Scene.adaptive_ppm = PointerProperty(
        name="Adaptive PPM Settings", description="Adaptive PPM render settings", type=AdaptivePPMSceneSettings)
    bpy.types.ViewLayer.adaptive_ppm = PointerProperty(
        name="Adaptive PPM Passes", description="Adaptive PPM render passes", type=AdaptivePPMViewLayerSettings)


def remove_pointers():
    del bpy.types.Scene.adaptive_ppm
    del bpy.types.ViewLayer.adaptive_ppm
