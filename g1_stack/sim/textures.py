"""Texture images the project generates (MuJoCo's builtins are checker, gradient, flat and random marks): wood grain,
floor tiles, carpet noise and stripes, each an (n, n, 3) uint8 image from two colours and a generator, drawn with
numpy."""

from __future__ import annotations

import numpy as np

IMAGE_TEXTURES = ("wood", "tiles", "carpet", "stripes")


def _mix(t: np.ndarray, rgb1, rgb2) -> np.ndarray:
    """Blend two colours (0-1 each) by ``t`` (n, n) in [0, 1] -> uint8 image."""
    t = np.clip(t, 0.0, 1.0)[..., None]
    img = (1.0 - t) * np.asarray(rgb1, float) + t * np.asarray(rgb2, float)
    return np.round(255 * np.clip(img, 0.0, 1.0)).astype(np.uint8)


def _noise(rng: np.random.Generator, n: int, blur_px: float) -> np.ndarray:
    """White noise smoothed by a Gaussian of ``blur_px`` in the Fourier domain (so it tiles without seams),
    rescaled to [0, 1]."""
    f = np.fft.fftfreq(n)
    kernel = np.exp(-2 * (np.pi * blur_px) ** 2 * (f[:, None] ** 2 + f[None, :] ** 2))
    z = np.real(np.fft.ifft2(np.fft.fft2(rng.standard_normal((n, n))) * kernel))
    return (z - z.min()) / max(float(z.max() - z.min()), 1e-9)


def wood(rng, n, rgb1, rgb2) -> np.ndarray:
    """Growth rings about a centre off the image, bent by low-frequency noise, with fine grain."""
    y, x = np.mgrid[0:n, 0:n] / n
    cx, cy = rng.uniform(-1.5, -0.5), rng.uniform(0.0, 1.0)
    r = np.hypot((x - cx) * rng.uniform(0.2, 0.5), y - cy) + 0.08 * _noise(rng, n, n / 8)
    rings = 0.5 + 0.5 * np.sin(2 * np.pi * rng.uniform(8, 20) * r)
    return _mix(0.75 * rings**3 + 0.25 * _noise(rng, n, 0.7), rgb1, rgb2)


def tiles(rng, n, rgb1, rgb2) -> np.ndarray:
    """Square tiles of slightly varying shade between grout lines (``rgb2``)."""
    k = int(rng.integers(2, 5))
    y, x = np.mgrid[0:n, 0:n] * k / n
    shade = rng.uniform(-0.12, 0.12, (k, k))[y.astype(int) % k, x.astype(int) % k]
    grout = (np.minimum(x % 1, y % 1) < rng.uniform(0.04, 0.1)).astype(float)
    base = _mix(np.zeros((n, n)), np.clip(np.asarray(rgb1, float), 0, 1), rgb2).astype(float) / 255
    img = np.clip(base + shade[..., None], 0, 1)
    img = (1 - grout[..., None]) * img + grout[..., None] * np.asarray(rgb2, float)
    return np.round(255 * img).astype(np.uint8)


def carpet(rng, n, rgb1, rgb2) -> np.ndarray:
    """Fibre noise: fine noise over a mottled low-frequency pattern."""
    return _mix(0.6 * _noise(rng, n, n / 16) + 0.4 * _noise(rng, n, 0.6), rgb1, rgb2)


def stripes(rng, n, rgb1, rgb2) -> np.ndarray:
    """Parallel bands at a random angle and width, soft-edged."""
    y, x = np.mgrid[0:n, 0:n] / n
    a = rng.uniform(0, np.pi)
    s = np.cos(a) * x + np.sin(a) * y
    return _mix(0.5 + 0.5 * np.tanh(4 * np.sin(2 * np.pi * rng.uniform(2, 5) * s)), rgb1, rgb2)


GENERATORS = {"wood": wood, "tiles": tiles, "carpet": carpet, "stripes": stripes}


def texture_image(kind: str, rng: np.random.Generator, rgb1, rgb2, n: int = 128) -> np.ndarray:
    """An (n, n, 3) uint8 texture of ``kind`` (``IMAGE_TEXTURES``) in the two colours."""
    if kind not in GENERATORS:
        raise ValueError(f"texture: unknown image texture {kind!r}; allowed: {', '.join(IMAGE_TEXTURES)}")
    return GENERATORS[kind](rng, n, rgb1, rgb2)
