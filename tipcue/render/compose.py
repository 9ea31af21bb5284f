"""Frames made of several views (the chase view with the imager's view inset) and a text overlay."""

from __future__ import annotations

import numpy as np

INSET_FRACTION = 0.34  # inset width / frame width


def crosshair(img: np.ndarray, color=(255, 255, 0), gap_frac: float = 0.08, len_frac: float = 0.12) -> np.ndarray:
    """Draw a centre crosshair (four ticks around a gap) on ``img`` [H, W, 3] in place."""
    h, w = img.shape[:2]
    cy, cx = h // 2, w // 2
    gap, ln = max(2, int(gap_frac * min(h, w))), max(3, int(len_frac * min(h, w)))
    c = np.asarray(color, dtype=np.uint8)
    img[cy, max(0, cx - gap - ln) : cx - gap] = c
    img[cy, cx + gap + 1 : cx + gap + 1 + ln] = c
    img[max(0, cy - gap - ln) : cy - gap, cx] = c
    img[cy + gap + 1 : cy + gap + 1 + ln, cx] = c
    return img


def compose_frame(renderer, sat: int, width: int, height: int, *, markers: bool = True) -> np.ndarray:
    """The chase view of ``sat`` with its boresight (imager) view inset in the top-right corner,
    framed in the satellite's colour and marked with a crosshair. ``renderer`` is posed already."""
    frame = renderer.render(None, "chase", sat, width=width, height=height, markers=markers)
    iw = max(16, int(INSET_FRACTION * width))
    ih = max(16, int(iw * 0.75))
    inset = renderer.render(None, "boresight", sat, width=iw, height=ih, markers=markers)
    crosshair(inset)
    border = 2
    color = (np.asarray(renderer.colors[sat][:3]) * 255).astype(np.uint8)
    x0, y0 = width - iw - border - 6, 6
    frame[y0 : y0 + ih + 2 * border, x0 : x0 + iw + 2 * border] = color
    frame[y0 + border : y0 + border + ih, x0 + border : x0 + border + iw] = inset
    return frame


def overlay_text(frame: np.ndarray, lines: list[str], *, xy=(8, 6), color=(255, 255, 255)) -> np.ndarray:
    """Write ``lines`` on ``frame`` (a copy) with Pillow's default font; returns the frame unchanged
    if Pillow is not installed (it comes with the ``render`` extra's matplotlib)."""
    try:
        from PIL import Image, ImageDraw, ImageFont
    except ImportError:
        return frame
    img = Image.fromarray(frame)
    draw = ImageDraw.Draw(img)
    size = max(10, frame.shape[0] // 34)
    try:
        font = ImageFont.load_default(size=size)
    except Exception:  # Pillow < 10.1 or without FreeType: the small bitmap font
        font = ImageFont.load_default()
    x, y = xy
    for line in lines:
        draw.text((x + 1, y + 1), line, fill=(0, 0, 0), font=font)
        draw.text((x, y), line, fill=tuple(color), font=font)
        y += int(size * 1.3)
    return np.asarray(img)
