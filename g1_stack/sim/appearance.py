"""Appearance randomisation: the textures, colours, materials and lights of a scene and the head camera's image
effects, drawn per seed from a family's ranges.

Families: ``plain`` is the flat-shaded world (the items' own colours, a checker floor, one light, no camera
effects); ``train`` is what the planner's data are drawn from; ``novel`` is held out for evaluation. No set or range
of ``novel`` overlaps ``train``'s (``families_disjoint``, checked by the tests), so nothing trained or tuned on
``train`` has seen it. The appearance is drawn from its own random stream: a seed's geometry is the same in every
family of the same generator.
"""

from __future__ import annotations

import colorsys
from dataclasses import dataclass, field, fields

import cv2
import numpy as np

from .textures import IMAGE_TEXTURES, texture_image

BUILTIN_TEXTURES = ("flat", "checker", "gradient", "marks")  # MuJoCo's (marks: random dots on a flat colour)
TEXTURES = BUILTIN_TEXTURES + IMAGE_TEXTURES
FAMILIES = ("plain", "train", "novel")


@dataclass(frozen=True)
class ColourRange:
    """Colours drawn in HSV: any hue, saturation and value (brightness) in these ranges."""

    saturation: tuple[float, float]
    value: tuple[float, float]


@dataclass(frozen=True)
class AppearanceRanges:
    """What one family draws from: texture kinds per surface, colours, texture scale, materials, lights, camera."""

    floor_textures: tuple[str, ...]
    wall_textures: tuple[str, ...]
    furniture_textures: tuple[str, ...]  # tables, obstacles
    object_textures: tuple[str, ...]
    colours: ColourRange
    texture_repeat_per_m: tuple[float, float]
    specular: tuple[float, float]
    shininess: tuple[float, float]
    lights: tuple[int, int]  # how many (each with a random direction)
    light_intensity: tuple[float, float]  # diffuse, per light
    light_tint: tuple[float, float]  # |warm (+) or cool (-) shift| of a light's colour
    light_elevation_deg: tuple[float, float]
    shadow_probability: float  # a scene's lights cast shadows with this probability
    exposure: tuple[float, float]  # image gain
    white_balance: tuple[float, float]  # |per-channel gain - 1|
    noise_sigma: tuple[float, float]  # sensor noise, in 8-bit levels
    blur_sigma_px: tuple[float, float]
    jpeg_quality: tuple[int, int]


TRAIN = AppearanceRanges(
    floor_textures=("flat", "checker", "gradient", "marks", "wood", "tiles"),
    wall_textures=("flat", "gradient", "marks"),
    furniture_textures=("flat", "wood", "checker"),
    object_textures=("flat", "gradient"),
    colours=ColourRange(saturation=(0.0, 0.75), value=(0.1, 1.0)),
    texture_repeat_per_m=(0.3, 1.5), specular=(0.0, 0.3), shininess=(0.0, 0.4),
    lights=(1, 2), light_intensity=(0.3, 0.8), light_tint=(0.0, 0.1), light_elevation_deg=(45.0, 90.0),
    shadow_probability=0.5,
    exposure=(0.75, 1.25), white_balance=(0.0, 0.08), noise_sigma=(0.0, 5.0), blur_sigma_px=(0.0, 0.6),
    jpeg_quality=(60, 95),
)
NOVEL = AppearanceRanges(
    floor_textures=("carpet", "stripes"),
    wall_textures=("tiles", "stripes"),
    furniture_textures=("carpet", "stripes", "tiles"),
    object_textures=("stripes", "marks"),
    colours=ColourRange(saturation=(0.8, 1.0), value=(0.1, 1.0)),
    texture_repeat_per_m=(1.8, 3.0), specular=(0.35, 0.7), shininess=(0.5, 0.9),
    lights=(3, 4), light_intensity=(0.15, 0.28), light_tint=(0.15, 0.3), light_elevation_deg=(20.0, 40.0),
    shadow_probability=1.0,
    exposure=(1.3, 1.5), white_balance=(0.1, 0.18), noise_sigma=(6.0, 9.0), blur_sigma_px=(0.7, 1.1),
    jpeg_quality=(35, 55),
)
RANGES = {"train": TRAIN, "novel": NOVEL}


@dataclass
class Surface:
    """A material: a texture of two colours (0-1 RGB), its scale, specular and shininess; ``seed`` draws an image
    texture."""

    texture: str
    rgb1: tuple[float, float, float]
    rgb2: tuple[float, float, float]
    repeat_per_m: float
    specular: float
    shininess: float
    seed: int = 0


@dataclass
class Light:
    dir: tuple[float, float, float]
    diffuse: tuple[float, float, float]


@dataclass
class CameraEffects:
    """Applied to every head-camera image in this order: exposure and white balance, blur, noise, JPEG."""

    exposure: float = 1.0
    white_balance: tuple[float, float, float] = (1.0, 1.0, 1.0)
    blur_sigma_px: float = 0.0
    noise_sigma: float = 0.0
    jpeg_quality: int = 100


@dataclass
class Appearance:
    family: str
    floor: Surface
    walls: Surface
    items: dict[str, Surface] = field(default_factory=dict)  # per item name (walls share ``walls``)
    lights: list[Light] = field(default_factory=list)
    shadows: bool = False
    camera: CameraEffects = field(default_factory=CameraEffects)


def _colour(rng: np.random.Generator, c: ColourRange) -> tuple[float, float, float]:
    return tuple(float(x) for x in colorsys.hsv_to_rgb(rng.uniform(), rng.uniform(*c.saturation), rng.uniform(*c.value)))


def _surface(rng, r: AppearanceRanges, textures: tuple[str, ...]) -> Surface:
    c1 = _colour(rng, r.colours)
    # the second colour: a darker or lighter shade of the first, or another colour of the range
    c2 = _colour(rng, r.colours) if rng.uniform() < 0.5 else tuple(float(x) * rng.uniform(0.5, 0.85) for x in c1)
    return Surface(str(textures[rng.integers(len(textures))]), c1, c2, float(rng.uniform(*r.texture_repeat_per_m)),
                   float(rng.uniform(*r.specular)), float(rng.uniform(*r.shininess)), int(rng.integers(2**31)))


def sample_appearance(scene, family: str, seed: int) -> Appearance | None:
    """The family's appearance for ``scene`` (None for ``plain``), from its own stream of ``seed``."""
    if family not in FAMILIES:
        raise ValueError(f"scene.appearance: unknown family {family!r}; allowed: {', '.join(FAMILIES)}")
    if family == "plain":
        return None
    r = RANGES[family]
    rng = np.random.default_rng([seed, 0xA99E, FAMILIES.index(family)])
    app = Appearance(family, _surface(rng, r, r.floor_textures), _surface(rng, r, r.wall_textures))
    for it in scene.items:
        if it.kind in ("table", "obstacle"):
            app.items[it.name] = _surface(rng, r, r.furniture_textures)
        elif it.kind == "object":
            app.items[it.name] = _surface(rng, r, r.object_textures)
    for _ in range(int(rng.integers(r.lights[0], r.lights[1] + 1))):
        az, el = rng.uniform(-np.pi, np.pi), np.deg2rad(rng.uniform(*r.light_elevation_deg))
        d = -np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
        tint = rng.uniform(*r.light_tint) * (1.0 if rng.uniform() < 0.5 else -1.0)
        colour = np.clip(np.array([1.0 + tint, 1.0, 1.0 - tint]), 0.0, 1.5) * rng.uniform(*r.light_intensity)
        app.lights.append(Light(tuple(float(x) for x in d), tuple(float(x) for x in colour)))
    app.shadows = bool(rng.uniform() < r.shadow_probability)
    wb = 1.0 + rng.uniform(*r.white_balance, size=3) * rng.choice([-1.0, 1.0], size=3)
    app.camera = CameraEffects(float(rng.uniform(*r.exposure)), tuple(float(x) for x in wb),
                               float(rng.uniform(*r.blur_sigma_px)), float(rng.uniform(*r.noise_sigma)),
                               int(rng.integers(r.jpeg_quality[0], r.jpeg_quality[1] + 1)))
    return app


def apply_camera_effects(rgb: np.ndarray, fx: CameraEffects, rng: np.random.Generator) -> np.ndarray:
    """The image as a camera with these effects gives it (uint8 in, uint8 out)."""
    img = rgb.astype(np.float32) * (fx.exposure * np.asarray(fx.white_balance, np.float32))
    if fx.blur_sigma_px > 0.05:
        img = cv2.GaussianBlur(img, (0, 0), fx.blur_sigma_px)
    if fx.noise_sigma > 0:
        img = img + rng.normal(0.0, fx.noise_sigma, img.shape).astype(np.float32)
    out = np.clip(np.round(img), 0, 255).astype(np.uint8)
    if fx.jpeg_quality < 100:
        ok, buf = cv2.imencode(".jpg", out[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, int(fx.jpeg_quality)])
        out = cv2.imdecode(buf, cv2.IMREAD_COLOR)[..., ::-1].copy()
    return out


def add_material(spec, name: str, s: Surface):
    """A material (and its texture) for a surface in a ``MjSpec``; returns the material's name."""
    import mujoco

    tex_kw = dict(name=f"{name}_tex", type=mujoco.mjtTexture.mjTEXTURE_2D)
    if s.texture in IMAGE_TEXTURES:
        img = texture_image(s.texture, np.random.default_rng(s.seed), s.rgb1, s.rgb2)
        tex = spec.add_texture(**tex_kw, width=img.shape[1], height=img.shape[0], nchannel=3)
        tex.data = img.tobytes()
    else:
        builtin = {"flat": mujoco.mjtBuiltin.mjBUILTIN_FLAT, "marks": mujoco.mjtBuiltin.mjBUILTIN_FLAT,
                   "checker": mujoco.mjtBuiltin.mjBUILTIN_CHECKER, "gradient": mujoco.mjtBuiltin.mjBUILTIN_GRADIENT}
        tex = spec.add_texture(**tex_kw, builtin=builtin[s.texture], width=128, height=128, rgb1=list(s.rgb1),
                               rgb2=list(s.rgb2))
        if s.texture == "marks":
            tex.mark, tex.markrgb, tex.random = mujoco.mjtMark.mjMARK_RANDOM, list(s.rgb2), 0.05
    mat = spec.add_material(name=name, texrepeat=[s.repeat_per_m, s.repeat_per_m], texuniform=True,
                            specular=s.specular, shininess=s.shininess)
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = tex.name
    return name


def families_disjoint(a: AppearanceRanges, b: AppearanceRanges) -> list[str]:
    """The fields of two families' ranges that overlap (empty: no set or range is shared). Texture sets: no kind
    in common; ranges: no value in common (a colour range: disjoint saturation or value); counts: no count in
    common; a probability: a different value."""
    shared = []
    for f in fields(AppearanceRanges):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, ColourRange):
            ok = _apart(x.saturation, y.saturation) or _apart(x.value, y.value)
        elif isinstance(x, tuple) and x and isinstance(x[0], str):
            ok = not set(x) & set(y)
        elif isinstance(x, tuple):
            ok = _apart(x, y)
        else:
            ok = x != y
        if not ok:
            shared.append(f.name)
    return shared


def _apart(r1, r2) -> bool:
    return r1[1] < r2[0] or r2[1] < r1[0]
