"""scene.adaptive_ppm as the native engine's Settings: what the final render (engine.py) and
the viewport (viewport.py) both send."""


def native_settings(native, settings, transparent, error_estimate=False):
    """native.Settings from scene.adaptive_ppm (the names match one to one). error_estimate: keep
    the engine's error estimate (Noise Threshold and the Error pass read it; 72 bytes a pixel)."""
    return native.Settings(**native_settings_keywords(settings, transparent, error_estimate))


def final_gathering(settings):
    """Whether the engine gathers finally: Indirect Light 'FINAL_GATHER' reads the photons beside
    sampled direct light; with Direct Light 'PHOTONS' the photons carry everything (the panel
    greys Indirect Light out)."""
    return settings.indirect_light == 'FINAL_GATHER' and settings.direct_light == 'SAMPLED'


def needs_error_estimate(settings, view_layer_passes):
    """Whether a final render reads the engine's error estimate: Noise Threshold stops by it, and the
    Error pass is its map (view_layer_passes: view_layer.adaptive_ppm)."""
    return settings.noise_threshold > 0.0 or bool(view_layer_passes.use_pass_error)


def native_settings_keywords(settings, transparent, error_estimate=False):
    """The keywords of native.Settings from scene.adaptive_ppm: all the engine reads of them
    (the viewport compares them to tell whether a change concerns it)."""
    return dict(
        photons_per_pass=settings.photons_per_pass,
        alpha_mode=settings.alpha_mode,
        beta=settings.beta,
        alpha=settings.alpha,
        alpha_min=min(settings.alpha_min, settings.alpha_max),
        alpha_max=max(settings.alpha_min, settings.alpha_max),
        gradient_scale=settings.gradient_scale,
        gradient_sigmas=settings.gradient_sigmas,
        kernel=settings.kernel,
        direct_light=settings.direct_light,
        indirect_light='FINAL_GATHER' if final_gathering(settings) else 'PHOTONS',
        initial_radius=settings.initial_radius if settings.initial_radius_mode == 'WORLD' else 0.0,
        initial_radius_pixels=settings.initial_radius_pixels,
        max_bounces=settings.max_bounces,
        seed=settings.seed,
        threads=settings.threads,
        transparent_background=bool(transparent),
        error_estimate=bool(error_estimate),
    )
