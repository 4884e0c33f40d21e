"""Annotations drawn onto rendered RGB images (Pillow, which matplotlib already requires): a
text panel (the video's status lines) and, for the orthographic top view, a scale bar and the
world's x/y axes. Pure image work: no MuJoCo, the caller passes the pixel scale."""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray
from PIL import Image, ImageDraw, ImageFont

RGB = NDArray[np.uint8]
PANEL_ALPHA = 170  # of 255: the scene stays visible under the status panel


@lru_cache(maxsize=8)
def font(size_px: int) -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    """Pillow's bundled font at ``size_px`` (its bitmap default where FreeType is missing)."""
    try:
        return ImageFont.load_default(size=size_px)
    except (TypeError, OSError):  # pragma: no cover - Pillow without FreeType
        return ImageFont.load_default()


def text_size_px(img_height: int) -> int:
    """Text height for an image: 1/30 of its height, at least 11 px (readable at 540 p)."""
    return max(11, img_height // 30)


def draw_text_panel(img: RGB, lines: Sequence[str], xy: tuple[int, int] = (8, 8)) -> RGB:
    """``lines`` in white on a translucent dark box whose top-left corner is ``xy``."""
    if not lines:
        return img
    base = Image.fromarray(img).convert("RGBA")
    layer = Image.new("RGBA", base.size, (0, 0, 0, 0))
    d = ImageDraw.Draw(layer)
    f = font(text_size_px(img.shape[0]))
    pad, gap = 6, 3
    heights: list[int] = []
    widths: list[int] = []
    for s in lines:
        x0, y0, x1, y1 = d.textbbox((0, 0), s, font=f)
        widths.append(int(x1 - x0))
        heights.append(int(y1 - min(y0, 0)))
    w, h = max(widths) + 2 * pad, sum(heights) + gap * (len(lines) - 1) + 2 * pad
    d.rectangle((xy[0], xy[1], xy[0] + w, xy[1] + h), fill=(0, 0, 0, PANEL_ALPHA))
    y = xy[1] + pad
    for s, hh in zip(lines, heights, strict=True):
        d.text((xy[0] + pad, y), s, font=f, fill=(255, 255, 255, 255))
        y += hh + gap
    return np.asarray(Image.alpha_composite(base, layer).convert("RGB")).copy()


def nice_length_m(target_m: float) -> float:
    """The largest 1, 2 or 5 x 10^k not above ``target_m`` (a scale bar's length)."""
    k = math.floor(math.log10(target_m))
    for m in (5.0, 2.0, 1.0):
        if m * 10.0**k <= target_m:
            return m * 10.0**k
    return 10.0**k  # pragma: no cover - unreachable for target_m > 0


def _fmt_m(v: float) -> str:
    return f"{v:g} m" if v >= 1.0 else f"{v * 100:g} cm"


def draw_scale_and_axes(img: RGB, m_per_px: float) -> RGB:
    """A scale bar (bottom left, about a fifth of the width) and the world x/y axes (bottom
    right) on a top view whose image right is world +x and image up is world +y."""
    h, w = img.shape[:2]
    L_m = nice_length_m(0.2 * w * m_per_px)
    L_px = int(round(L_m / m_per_px))
    base = Image.fromarray(img).convert("RGBA")
    layer = Image.new("RGBA", base.size, (0, 0, 0, 0))
    d = ImageDraw.Draw(layer)
    f = font(text_size_px(h))
    th = text_size_px(h)
    m = max(10, h // 40)
    x0, y0 = m, h - m - th - 10
    d.rectangle((x0 - 6, y0 - th - 10, x0 + L_px + 6, h - m + 2), fill=(255, 255, 255, 200))
    x1 = x0 + L_px - 1  # Pillow's rectangles include both ends: the bar is L_px wide
    d.rectangle((x0, y0, x1, y0 + 8), fill=(0, 0, 0, 255))
    d.rectangle((x0 + L_px // 2, y0, x1, y0 + 8), fill=(255, 255, 255, 255),
                outline=(0, 0, 0, 255))
    d.text((x0, y0 - th - 6), f"0 - {_fmt_m(L_m)}", font=f, fill=(0, 0, 0, 255))
    a = max(40, h // 10)
    ox, oy = w - m - a - th, h - m - th
    d.rectangle((ox - 8, oy - a - th - 14, ox + a + th + 4, oy + 8), fill=(255, 255, 255, 200))
    for (dx, dy), lab in (((a, 0), "x"), ((0, -a), "y")):
        tip = (ox + dx, oy + dy)
        d.line((ox, oy, *tip), fill=(0, 0, 0, 255), width=3)
        ux, uy = np.sign(dx), np.sign(dy)
        d.polygon([tip, (tip[0] - 9 * ux - 5 * uy, tip[1] - 9 * uy - 5 * ux),
                   (tip[0] - 9 * ux + 5 * uy, tip[1] - 9 * uy + 5 * ux)], fill=(0, 0, 0, 255))
        d.text((tip[0] + 4 * ux - (th // 3 if uy else 0), tip[1] - (th + 2) * (uy < 0)
                - (th // 2 if ux else 0)), lab, font=f, fill=(0, 0, 0, 255))
    return np.asarray(Image.alpha_composite(base, layer).convert("RGB")).copy()


def draw_legend(img: RGB, entries: Sequence[tuple[str, tuple[int, int, int]]],
                margin_px: int = 8) -> RGB:
    """A colour key (a swatch and a label per entry) on a light box in the top right corner
    (the top left is the video's status panel)."""
    base = Image.fromarray(img).convert("RGBA")
    layer = Image.new("RGBA", base.size, (0, 0, 0, 0))
    d = ImageDraw.Draw(layer)
    th = text_size_px(img.shape[0])
    f = font(th)
    pad, row = 6, th + 6
    w = max(int(d.textlength(s, font=f)) for s, _ in entries) + th + 3 * pad
    xy = (img.shape[1] - margin_px - w, margin_px)
    d.rectangle((xy[0], xy[1], xy[0] + w, xy[1] + row * len(entries) + pad),
                fill=(255, 255, 255, 200))
    for i, (label, rgb) in enumerate(entries):
        y = xy[1] + pad + i * row
        d.rectangle((xy[0] + pad, y + 2, xy[0] + pad + th, y + th), fill=(*rgb, 255),
                    outline=(0, 0, 0, 255))
        d.text((xy[0] + 2 * pad + th, y), label, font=f, fill=(0, 0, 0, 255))
    return np.asarray(Image.alpha_composite(base, layer).convert("RGB")).copy()
