"""Overlay labels that never overlap on screen: wanted labels in priority order, each placed at its anchor or
moved just beside it (above, below, right, left), or dropped when every place is taken by a more important one.

The layout works in the pixels of the client's camera (viser reports its pose, field of view and image size),
with a conservative estimate of a label's box: viser draws screen labels 12 CSS px tall per unit of
``font_screen_scale``, and the renderer's pixels may be up to 1/0.75 of CSS pixels under adaptive resolution.
Pure functions: no viser.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

EM_CSS_PX = 12.0  # viser: screen-mode labels are 12 CSS px per unit of font_screen_scale
DPR_SLACK = 1.0 / 0.75  # the renderer's pixels per CSS pixel can reach this under adaptive DPR
CHAR_EM = 0.62  # a character's advance, in em (a generous average for digits and lower case)
PAD_EM = 0.9  # the label's background padding, both sides together, in em
LINE_EM = 1.7  # a label's box height, in em
GAP_PX = 3.0  # least space between two boxes


@dataclass(frozen=True)
class Wish:
    text: str
    anchor: np.ndarray  # world, m
    priority: float  # lower is more important
    scale: float = 1.0  # font_screen_scale


@dataclass(frozen=True)
class Placed:
    text: str
    position: np.ndarray  # world, m (the label's centre)
    scale: float
    rect: tuple[float, float, float, float] | None  # x0, y0, x1, y1 in the camera's pixels (None: no camera)


@dataclass(frozen=True)
class CameraView:
    position: np.ndarray
    wxyz: np.ndarray
    fov_rad: float  # vertical
    width_px: float
    height_px: float

    @classmethod
    def of(cls, camera) -> "CameraView | None":
        """From a viser ``CameraHandle``; None when the client has not reported a usable camera yet."""
        try:
            w, h, fov = float(camera.image_width), float(camera.image_height), float(camera.fov)
            pos, wxyz = np.asarray(camera.position, dtype=float), np.asarray(camera.wxyz, dtype=float)
        except (AttributeError, TypeError, ValueError):
            return None
        if not (w > 0 and h > 0 and 0 < fov < np.pi and np.isfinite(pos).all() and np.isfinite(wxyz).all()):
            return None
        return cls(pos, wxyz, fov, w, h)

    def rotation(self) -> np.ndarray:
        w, x, y, z = self.wxyz / max(np.linalg.norm(self.wxyz), 1e-12)
        return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                         [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                         [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])

    @property
    def focal_px(self) -> float:
        return 0.5 * self.height_px / np.tan(0.5 * self.fov_rad)

    def project(self, p: np.ndarray) -> tuple[float, float, float] | None:
        """Pixel (x, y) and depth of a world point; viser cameras follow OpenCV (+z forward, +y down)."""
        c = self.rotation().T @ (np.asarray(p, dtype=float) - self.position)
        if c[2] <= 1e-6:
            return None
        f = self.focal_px
        return self.width_px / 2 + f * c[0] / c[2], self.height_px / 2 + f * c[1] / c[2], float(c[2])

    def unproject_offset(self, p: np.ndarray, dx_px: float, dy_px: float) -> np.ndarray:
        """``p`` moved by (dx, dy) pixels in the image plane, at its own depth."""
        R = self.rotation()
        c = R.T @ (np.asarray(p, dtype=float) - self.position)
        f = self.focal_px
        c = c + np.array([dx_px * c[2] / f, dy_px * c[2] / f, 0.0])
        return self.position + R @ c


def box_size_px(text: str, scale: float) -> tuple[float, float]:
    em = EM_CSS_PX * scale * DPR_SLACK
    return (len(text) * CHAR_EM + PAD_EM) * em, LINE_EM * em


def _overlaps(a, b) -> bool:
    return not (a[2] + GAP_PX <= b[0] or b[2] + GAP_PX <= a[0] or a[3] + GAP_PX <= b[1] or b[3] + GAP_PX <= a[1])


def layout(wishes: list[Wish], camera: CameraView | None, *, max_labels: int,
           min_separation_m: float = 0.06) -> list[Placed]:
    """Place ``wishes`` (most important first after sorting by priority) without overlap, at most ``max_labels``.

    With a camera: each label at its anchor, else just above, below, right or left of it, else dropped. Labels
    behind the camera or outside the image are dropped. Without one: anchors closer than ``min_separation_m`` to a
    placed label are dropped."""
    placed: list[Placed] = []
    for wish in sorted(wishes, key=lambda w: w.priority):
        if len(placed) >= max_labels:
            break
        anchor = np.asarray(wish.anchor, dtype=float)
        if camera is None:
            if all(np.linalg.norm(anchor - p.position) >= min_separation_m for p in placed):
                placed.append(Placed(wish.text, anchor, wish.scale, None))
            continue
        proj = camera.project(anchor)
        if proj is None:
            continue
        x, y, _ = proj
        w, h = box_size_px(wish.text, wish.scale)
        for (dx, dy), rect in candidates(x, y, w, h):
            if rect[0] < 0 or rect[1] < 0 or rect[2] > camera.width_px or rect[3] > camera.height_px:
                continue
            if any(p.rect is not None and _overlaps(rect, p.rect) for p in placed):
                continue
            position = anchor if (dx, dy) == (0.0, 0.0) else camera.unproject_offset(anchor, dx, dy)
            placed.append(Placed(wish.text, position, wish.scale, rect))
            break
    return placed


def candidates(x: float, y: float, w: float, h: float):
    """The places a label of box (w, h) may take around its anchor's pixel (x, y), in order of preference:
    ((dx, dy), (x0, y0, x1, y1)) for at the anchor, above, below, right, left."""
    for dx, dy in ((0.0, 0.0), (0.0, -h - GAP_PX), (0.0, h + GAP_PX), (w / 2 + 8.0, 0.0), (-w / 2 - 8.0, 0.0)):
        cx, cy = x + dx, y + dy
        yield (dx, dy), (cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2)


def boxes_now(placed: list[Placed], camera: CameraView) -> list[Placed]:
    """``placed`` with their boxes as ``camera`` sees them now (projected again; off-screen ones left out)."""
    out = []
    for p in placed:
        proj = camera.project(p.position)
        if proj is None:
            continue
        w, h = box_size_px(p.text, p.scale)
        out.append(Placed(p.text, p.position, p.scale, (proj[0] - w / 2, proj[1] - h / 2, proj[0] + w / 2,
                                                        proj[1] + h / 2)))
    return out


def overlapping(placed: list[Placed]) -> list[tuple[str, str]]:
    """Pairs of placed labels whose boxes overlap (a check for tests)."""
    out = []
    for i, a in enumerate(placed):
        for b in placed[i + 1:]:
            if a.rect is not None and b.rect is not None and _overlaps(a.rect, b.rect):
                out.append((a.text, b.text))
    return out
