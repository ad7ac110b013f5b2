"""Helpers of the native-engine tests: scene geometry, cameras, rendering, statistics."""
import math

import numpy as np
import pytest

import adaptive_ppm_native as ppm  # the real built module; a missing build must fail loudly, not skip

# Rec. 709 luminance; only used on grey values in the tests, where any weights summing to 1 agree.
LUMINANCE = np.array([0.2126, 0.7152, 0.0722])


# ---------------------------------------------------------------- geometry

def quad(corner, edge_u, edge_v):
    """A parallelogram corner, corner+u, corner+u+v, corner+v; normal u x v (right-hand rule)."""
    c = np.asarray(corner, np.float64)
    u = np.asarray(edge_u, np.float64)
    v = np.asarray(edge_v, np.float64)
    positions = np.array([c, c + u, c + u + v, c + v])
    triangles = np.array([[0, 1, 2], [0, 2, 3]])
    return positions, triangles


def centered_quad(center, half_u, half_v):
    """Quad centred at center with half-edges half_u, half_v; normal half_u x half_v."""
    c = np.asarray(center, np.float64)
    hu = np.asarray(half_u, np.float64)
    hv = np.asarray(half_v, np.float64)
    return quad(c - hu - hv, 2 * hu, 2 * hv)


def box_inward(lo, hi):
    """The six faces of an axis-aligned box, normals pointing into the box: list of (positions, triangles)."""
    lo = np.asarray(lo, np.float64)
    hi = np.asarray(hi, np.float64)
    d = hi - lo
    ex, ey, ez = np.array([d[0], 0, 0]), np.array([0, d[1], 0]), np.array([0, 0, d[2]])
    return [
        quad(lo, ey, ez),                      # x = lo, normal +x
        quad(lo + ex, ez, ey),                 # x = hi, normal -x
        quad(lo, ez, ex),                      # y = lo, normal +y
        quad(lo + ey, ex, ez),                 # y = hi, normal -y
        quad(lo, ex, ey),                      # z = lo, normal +z
        quad(lo + ez, ey, ex),                 # z = hi, normal -z
    ]


def box_outward(lo, hi):
    """The six faces of an axis-aligned box with outward normals."""
    return [(p, t[:, ::-1].copy()) for p, t in box_inward(lo, hi)]


def uv_sphere(center, radius, segments=64, rings=32):
    """Triangulated sphere with outward normals (right-hand rule): (positions, triangles)."""
    c = np.asarray(center, np.float64)
    theta = np.linspace(0, math.pi, rings + 1)
    phi = np.linspace(0, 2 * math.pi, segments, endpoint=False)
    t, p = np.meshgrid(theta[1:-1], phi, indexing="ij")
    ring_pts = np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], -1).reshape(-1, 3)
    positions = np.vstack([[0, 0, 1], ring_pts, [0, 0, -1]]) * radius + c
    top, bottom = 0, len(positions) - 1

    def idx(ring, seg):
        return 1 + ring * segments + seg % segments

    tris = []
    for s in range(segments):
        tris.append([top, idx(0, s), idx(0, s + 1)])
        tris.append([bottom, idx(rings - 2, s + 1), idx(rings - 2, s)])
    for r in range(rings - 2):
        for s in range(segments):
            a, b = idx(r, s), idx(r, s + 1)
            c2, d = idx(r + 1, s), idx(r + 1, s + 1)
            tris.append([a, c2, d])
            tris.append([a, d, b])
    return positions, np.array(tris)


class SceneBuilder:
    """Collects meshes, materials and lights, then makes a ppm.Scene from flat arrays."""

    def __init__(self):
        self.positions, self.triangles, self.tri_material = [], [], []
        self.materials = []  # dicts: kind, color, ior, emission, roughness
        self.lights = []     # dicts
        self.world = None
        self._nverts = 0

    def material(self, kind="DIFFUSE", color=(0.8, 0.8, 0.8), ior=1.45, emission=(0.0, 0.0, 0.0), roughness=0.0,
                 lobes=None):
        """A one-lobe material of `kind`, or (lobes: lobe rows as ppm.records("lobe", ...) takes, without
        their material) any material."""
        self.materials.append(dict(kind=getattr(ppm, kind), color=color, ior=ior, emission=emission,
                                   roughness=roughness, lobes=lobes))
        return len(self.materials) - 1

    _LOBE_OF_KIND = {"DIFFUSE": "LOBE_DIFFUSE", "MIRROR": "LOBE_GLOSSY", "GLASS": "LOBE_GLASS", "GLOSSY": "LOBE_GLOSSY",
                     "METAL": "LOBE_METAL"}

    def _lobes(self):
        """Every material as lobe rows (when one of them needs lobes)."""
        kind_names = {getattr(ppm, name): name for name in self._LOBE_OF_KIND}
        rows = []
        for index, m in enumerate(self.materials):
            own = m["lobes"]
            if own is None:
                name = kind_names[m["kind"]]
                own = [dict(kind=getattr(ppm, self._LOBE_OF_KIND[name]), color=m["color"], tint=m["color"],
                            roughness=0.0 if name == "MIRROR" else m["roughness"], ior=m["ior"])]
            first = len(rows)
            for row in own:
                row = dict(row)
                if row.get("layer", -1) >= 0:
                    row["layer"] += first
                row["material"] = index
                rows.append(row)
        return ppm.records("lobe", rows)

    def mesh(self, positions, triangles, material):
        self.positions.append(np.asarray(positions, np.float64))
        self.triangles.append(np.asarray(triangles) + self._nverts)
        self.tri_material += [material] * len(triangles)
        self._nverts += len(positions)

    def meshes(self, parts, material):
        for p, t in parts:
            self.mesh(p, t, material)

    def light(self, kind, matrix, strength, normalize=True, radius=0.0, spot_size=math.radians(45),
              spot_blend=0.15, area_shape="SQUARE", area_size=(1.0, 1.0), soft_falloff=False, sun_angle=0.0):
        s = np.broadcast_to(np.asarray(strength, np.float64), (3,))
        self.lights.append(dict(kind=getattr(ppm, kind), matrix=np.asarray(matrix, np.float64), strength=s,
                                normalize=normalize, radius=radius, spot_size=spot_size,
                                spot_blend=spot_blend, area_shape=getattr(ppm, area_shape),
                                area_size=area_size, soft_falloff=soft_falloff, sun_angle=sun_angle))
        return len(self.lights) - 1

    def arrays(self, scale=1.0):
        """The keyword arrays of ppm.Scene; scale multiplies every length (geometry and light matrices)."""
        a = dict(
            positions=(np.vstack(self.positions) * scale).astype(np.float32),
            triangles=np.vstack(self.triangles).astype(np.uint32),
            triangle_material=np.array(self.tri_material, np.uint32),
            materials=ppm.records("material", [
                dict(kind=m["kind"], color=m["color"], ior=m["ior"], emission=m["emission"], roughness=m["roughness"])
                for m in self.materials]),
        )
        if any(m["lobes"] is not None for m in self.materials):
            a["lobes"] = self._lobes()
        rows = []
        for lt in self.lights:
            m = lt["matrix"].copy()
            m[:3, 3] *= scale
            m[:3, :3] *= scale
            rows.append(dict(lt, matrix=m, radius=lt["radius"] * scale))
        a["lights"] = ppm.records("light", rows)
        if self.world is not None:
            a["world"] = ppm.records("world", [dict(color=self.world)])
        return a

    def build(self, scale=1.0, **overrides):
        a = self.arrays(scale)
        a.update(overrides)
        return ppm.Scene(**a)


# ---------------------------------------------------------------- matrices

def normalize(v):
    v = np.asarray(v, np.float64)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def frame_looking(position, forward, up_hint=(0.0, 0.0, 1.0), scale=(1.0, 1.0, 1.0)):
    """World matrix whose local -Z is `forward` (cameras and lights look along local -Z), local +Y up."""
    f = normalize(forward)
    up_hint = np.asarray(up_hint, np.float64)
    if abs(np.dot(f, normalize(up_hint))) > 0.999:
        up_hint = np.array([0.0, 1.0, 0.0]) if abs(f[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = normalize(np.cross(f, up_hint))
    y = np.cross(x, f)
    m = np.eye(4)
    m[:3, 0] = x * scale[0]
    m[:3, 1] = y * scale[1]
    m[:3, 2] = -f * scale[2]
    m[:3, 3] = position
    return m


def translation(position):
    m = np.eye(4)
    m[:3, 3] = position
    return m


def camera(matrix, resolution, scale=1.0, **kw):
    """A ppm.Camera; scale multiplies the position and the clip planes (for scaled scenes)."""
    m = np.array(matrix, np.float64)
    m[:3, 3] *= scale
    if kw.get("projection") == "ORTHOGRAPHIC":
        kw["ortho_scale"] = kw.get("ortho_scale", 6.0) * scale
    kw["clip_start"] = kw.get("clip_start", 0.1) * scale
    kw["clip_end"] = kw.get("clip_end", 1000.0) * scale
    return ppm.Camera(matrix_world=m.astype(np.float32), resolution=tuple(resolution), **kw)


def pinhole_directions(resolution, matrix, lens=50.0, sensor=36.0, sub=1):
    """Our own model of a square-pixel perspective camera (sensor fit AUTO): world ray directions
    (H, W, sub*sub, 3) through `sub` x `sub` stratified points of each pixel; row 0 = top."""
    w, h = resolution
    half = sensor / (2 * lens)
    fitted = max(w, h)
    offs = (np.arange(sub) + 0.5) / sub
    uu = (np.arange(w)[:, None] + offs[None, :]).reshape(-1)
    vv = (np.arange(h)[:, None] + offs[None, :]).reshape(-1)
    x = (uu - w / 2) / (fitted / 2) * half
    y = (h / 2 - vv) / (fitted / 2) * half
    X = x.reshape(w, sub)
    Y = y.reshape(h, sub)
    dx = np.broadcast_to(X[None, :, None, :], (h, w, sub, sub))
    dy = np.broadcast_to(Y[:, None, :, None], (h, w, sub, sub))
    local = np.stack([dx, dy, -np.ones_like(dx)], -1).reshape(h, w, sub * sub, 3)
    m = np.asarray(matrix, np.float64)
    return normalize(local @ m[:3, :3].T)


# ---------------------------------------------------------------- rendering

def settings(**kw):
    """ppm.Settings(**kw), where direct_light "FINAL_GATHER" (the conftest fixture's third mode) means
    sampled direct light with indirect_light 'FINAL_GATHER'."""
    if kw.get("direct_light") == "FINAL_GATHER":
        kw = {**kw, "direct_light": "SAMPLED", "indirect_light": "FINAL_GATHER"}
    return ppm.Settings(**kw)


def run(scene, cam, passes, **kw):
    """Renders `passes` passes; returns (rgba float64 (H, W, 4), renderer)."""
    r = ppm.Renderer(scene, cam, settings(**kw))
    for _ in range(passes):
        assert r.run_pass(), "run_pass returned False without cancel()"
    return read_image(r), r


def pass_in_background(renderer, interrupt):
    """run_pass() in a thread of its own while interrupt() runs in this one; what run_pass returned."""
    import threading
    returned = []
    worker = threading.Thread(target=lambda: returned.append(renderer.run_pass()))
    worker.start()
    interrupt()
    worker.join()
    return returned[0]


def read_image(r):
    out = np.full((r.height, r.width, 4), np.nan, np.float32)
    r.image(out)
    return out.astype(np.float64)


def read_map(r, name):
    out = np.full((r.height, r.width), np.nan, np.float32)
    getattr(r, name)(out)
    return out.astype(np.float64)


def assert_valid_render(r, img=None):
    """No NaN, no infinity, no negative value in the image or any per-pixel map; radii > 0 where photons are."""
    img = read_image(r) if img is None else img
    assert np.all(np.isfinite(img)), f"non-finite pixels at {np.argwhere(~np.isfinite(img))[:5].tolist()}"
    assert np.all(img >= 0), f"negative pixels at {np.argwhere(img < 0)[:5].tolist()}"
    for name in ("alpha", "radius", "s", "photon_count"):
        m = read_map(r, name)
        assert np.all(np.isfinite(m)), f"{name}: non-finite at {np.argwhere(~np.isfinite(m))[:5].tolist()}"
        assert np.all(m >= 0), f"{name}: negative at {np.argwhere(m < 0)[:5].tolist()}"
    # pixels that never saw a surface have no radius (0); every pixel that has photons keeps R > 0
    has = read_map(r, "photon_count") > 0
    assert np.all(read_map(r, "radius")[has] > 0), "a radius reached 0"
    a = read_map(r, "alpha")
    assert np.all(a <= 1), "alpha above 1"


def render_seeds(scene, cam, passes, seeds, **kw):
    """Independent renders, one per seed: rgb array (S, H, W, 3) and the last renderer."""
    imgs = []
    r = None
    for s in seeds:
        img, r = run(scene, cam, passes, seed=s, **kw)
        assert_valid_render(r, img)
        imgs.append(img[..., :3])
    return np.array(imgs), r


# ---------------------------------------------------------------- statistics

def box_mean(a, mask, size):
    """Mean of a (H, W, C) over a size x size window, counting only pixels inside mask."""
    h, w = mask.shape
    pad = size // 2
    am = np.where(mask[..., None], a, 0.0)
    num = np.zeros_like(am)
    cnt = np.zeros((h, w, 1))
    ap = np.pad(am, ((pad, pad), (pad, pad), (0, 0)))
    mp = np.pad(mask.astype(float), ((pad, pad), (pad, pad)))[..., None]
    for dy in range(size):
        for dx in range(size):
            num += ap[dy:dy + h, dx:dx + w]
            cnt += mp[dy:dy + h, dx:dx + w]
    return num / np.maximum(cnt, 1), cnt[..., 0]


def integrated_correlation(residuals, mask, max_lag):
    """Sum over lags |dx|,|dy| <= max_lag of the spatial autocorrelation of the residuals (S, H, W, C):
    the number of pixels whose noise is shared, so that var(mean of N pixels) = var(pixel) * A / N.
    Estimated from the data; at least 1."""
    S, h, w, C = residuals.shape
    r = np.where(mask[None, :, :, None], residuals, 0.0)
    var = np.sum(r * r) / max(1, S * C * mask.sum())
    if var == 0:
        return 1.0  # no noise at all (e.g. sampled light from a point): nothing is shared
    total = 0.0
    for dy in range(-max_lag, max_lag + 1):
        for dx in range(-max_lag, max_lag + 1):
            a = r[:, max(0, dy):h + min(0, dy), max(0, dx):w + min(0, dx)]
            b = r[:, max(0, -dy):h + min(0, -dy), max(0, -dx):w + min(0, -dx)]
            ma = mask[max(0, dy):h + min(0, dy), max(0, dx):w + min(0, dx)]
            mb = mask[max(0, -dy):h + min(0, -dy), max(0, -dx):w + min(0, -dx)]
            both = ma & mb
            n = both.sum()
            if n == 0:
                continue
            total += np.sum((a * b)[:, both]) / (S * C * n) / var
    return max(1.0, total)


def check_against_reference(samples, ref_lo, ref_hi, mask, k_pixel=5.5, k_global=4.5, what="", per_pixel=True):
    """Compares renders of several seeds (S, H, W, C) with a reference band [ref_lo, ref_hi] (the
    exact value, widened by the known kernel bias) on the pixels in mask.

    Noise: per-pixel variance across the S seeds, averaged over a 5x5 neighbourhood inside mask
    (about 25*(S-1) degrees of freedom), so sigma of the seed mean is sqrt(var/S). This assumes
    neighbouring pixels have similar noise, true for a fixed alpha; the adaptive alpha makes single
    pixels far noisier than their neighbours, so for it use per_pixel=False (global test only).
    Per pixel: the seed mean lies within k_pixel sigma of the band (Bonferroni over a few thousand
    values keeps a false alarm below 1e-4 at 5.5 sigma).
    Globally: the mean over mask lies within k_global sigma_global of the band's mean, where
    sigma_global = sqrt(mean(sigma^2) * A / N) and A is the measured integrated spatial correlation."""
    S = samples.shape[0]
    mean = samples.mean(0)
    var = samples.var(0, ddof=1)
    var_local, _ = box_mean(var, mask, 5)
    # Plus the engine's float32 rounding (a few ulp), for estimates without noise (sampled direct light
    # from a point or a sun is the same in every seed).
    sigma = np.sqrt(var_local / S) + 2e-6 * np.abs(ref_hi)
    lo = ref_lo - k_pixel * sigma
    hi = ref_hi + k_pixel * sigma
    bad = mask[..., None] & ((mean < lo) | (mean > hi)) & per_pixel
    detail = ""
    if bad.any():
        idx = np.argwhere(bad)[:5]
        detail = "; ".join(f"pixel {tuple(i)}: {mean[tuple(i)]:.5g} not in [{ref_lo[tuple(i)]:.5g}, "
                           f"{ref_hi[tuple(i)]:.5g}] +- {k_pixel}*{sigma[tuple(i)]:.3g}" for i in idx)
    assert not bad.any(), f"{what}: {bad.sum()} of {mask.sum() * mean.shape[-1]} values off: {detail}"

    resid = samples - mean[None]
    A = integrated_correlation(resid, mask, 6)
    n = mask.sum()
    for c in range(mean.shape[-1]):
        m = mean[..., c][mask].mean()
        band_lo = ref_lo[..., c][mask].mean()
        band_hi = ref_hi[..., c][mask].mean()
        sg = math.sqrt(np.mean(sigma[..., c][mask] ** 2) * A / n)
        assert band_lo - k_global * sg <= m <= band_hi + k_global * sg, (
            f"{what}: channel {c}: mean {m:.6g} outside [{band_lo:.6g}, {band_hi:.6g}] +- "
            f"{k_global}*{sg:.3g} (A={A:.1f}, N={n})")
    return mean, sigma


def chi2_sf(x, dof):
    """Upper tail probability of the chi-square distribution (regularized upper incomplete gamma)."""
    a, x = dof / 2.0, x / 2.0
    if x <= 0:
        return 1.0
    gln = math.lgamma(a)
    if x < a + 1:  # series for P
        term = total = 1.0 / a
        ap = a
        for _ in range(100000):
            ap += 1
            term *= x / ap
            total += term
            if abs(term) < abs(total) * 1e-15:
                break
        return max(0.0, 1.0 - total * math.exp(-x + a * math.log(x) - gln))
    b = x + 1 - a  # continued fraction for Q (Lentz)
    c = 1.0 / 1e-300
    d = 1.0 / b
    h = d
    for i in range(1, 100000):
        an = -i * (i - a)
        b += 2
        d = an * d + b
        d = 1e-300 if abs(d) < 1e-300 else d
        c = b + an / c
        c = 1e-300 if abs(c) < 1e-300 else c
        d = 1.0 / d
        delta = d * c
        h *= delta
        if abs(delta - 1) < 1e-15:
            break
    return math.exp(-x + a * math.log(x) - gln) * h


def chi_square_counts(counts, expected):
    """Pearson statistic and p-value of observed counts against expected counts (same shape)."""
    counts = np.asarray(counts, np.float64).ravel()
    expected = np.asarray(expected, np.float64).ravel()
    assert expected.min() >= 5, "bins too small for a chi-square test"
    stat = float(np.sum((counts - expected) ** 2 / expected))
    return stat, chi2_sf(stat, len(counts) - 1)


def weighted_bin_test(values, weights, expected_per_sample):
    """Chi-square-like test of a weighted histogram. values: (n,) bin index or -1; weights (n,);
    expected_per_sample (B,): expected sum of weights in each bin divided by n. Each bin's mean
    X_b = mean(w * [bin == b]) has standard error std(w*[bin==b])/sqrt(n); the statistic sum z_b^2
    is close to chi-square with B degrees of freedom."""
    n = len(values)
    B = len(expected_per_sample)
    stat = 0.0
    zs = []
    for b in range(B):
        x = np.where(values == b, weights, 0.0)
        m = x.mean()
        se = x.std(ddof=1) / math.sqrt(n)
        e = expected_per_sample[b]
        if se == 0:
            se = 1e-6 * max(abs(e), 1e-300)
        z = (m - e) / se
        zs.append(z)
        stat += z * z
    return stat, chi2_sf(stat, B), np.array(zs)
