"""A simple parametric face drawn from blendshape values: an RGB image and a RAW16 depth image (mm)."""

from __future__ import annotations

import cv2
import numpy as np

from .. import channels as C

RGB_SIZE = (320, 240)  # width, height
DEPTH_SIZE = (160, 120)
_IDX = {n: i for i, n in enumerate(C.names())}


def _v(values: np.ndarray, name: str) -> float:
    return float(values[_IDX[name]]) / 100.0


def mouth_shape(values: np.ndarray) -> tuple[float, float]:
    """Mouth half-width and half-height in units of face width, from jaw and lip channels."""
    wide = 0.5 * (_v(values, "LipsStretch_L") + _v(values, "LipsStretch_R") + _v(values, "MouthSmile_L") + _v(values, "MouthSmile_R"))
    narrow = _v(values, "LipsPucker") + 0.6 * _v(values, "LipsFunnel")
    open_ = _v(values, "JawOpen") * (1 - 0.9 * _v(values, "LipsTogether"))
    half_w = 0.16 + 0.08 * wide - 0.08 * narrow
    half_h = 0.012 + 0.16 * open_ + 0.03 * _v(values, "LipsFunnel")
    return max(half_w, 0.05), half_h


def render_rgb(values: np.ndarray, head: np.ndarray) -> np.ndarray:
    """BGR uint8 image (240, 320, 3) of the face for one frame."""
    w, h = RGB_SIZE
    img = np.full((h, w, 3), (60, 50, 40), np.uint8)
    cx = w / 2 + head[1] * 3 + head[3] * 2
    cy = h / 2 + head[0] * 3 + head[4] * 2
    fw, fh = 95, 115
    jaw = _v(values, "JawOpen")
    cv2.ellipse(img, (int(cx), int(cy + 6 * jaw)), (fw, int(fh + 10 * jaw)), float(head[2]), 0, 360, (150, 180, 225), -1, cv2.LINE_AA)
    for side, sign in (("L", -1), ("R", 1)):
        ex, ey = cx + sign * 38, cy - 25
        blink = _v(values, f"EyeBlink_{side}")
        wide = _v(values, f"EyeOpen_{side}")
        eh = max(1, int(11 * (1 - blink) * (1 + 0.5 * wide)))
        cv2.ellipse(img, (int(ex), int(ey)), (17, eh), 0, 0, 360, (245, 245, 245), -1, cv2.LINE_AA)
        gx = (_v(values, f"EyeOut_{side}") - _v(values, f"EyeIn_{side}")) * sign * 8
        gy = (_v(values, f"EyeDown_{side}") - _v(values, f"EyeUp_{side}")) * 6
        if eh > 3:
            cv2.circle(img, (int(ex + gx), int(ey + gy)), min(6, eh), (60, 40, 20), -1, cv2.LINE_AA)
        lift = 14 * (_v(values, "BrowsU_C") + _v(values, f"BrowsU_{side}")) / 2 - 8 * _v(values, f"BrowsD_{side}")
        by = int(ey - 20 - lift)
        cv2.line(img, (int(ex - 18), by + 3), (int(ex + 18), by), (40, 40, 60), 4, cv2.LINE_AA)
    half_w, half_h = mouth_shape(values)
    mx, my = int(cx), int(cy + 50 + 10 * jaw)
    smile = 6 * (_v(values, "MouthSmile_L") + _v(values, "MouthSmile_R")) / 2
    cv2.ellipse(img, (mx, my), (int(half_w * 2 * fw), max(2, int(half_h * 2 * fh))), 0, 0, 360, (40, 30, 120), -1, cv2.LINE_AA)
    cv2.ellipse(img, (mx, int(my - smile)), (int(half_w * 2 * fw), max(2, int(half_h * 2 * fh))), 0, 0, 360, (70, 70, 170), 3, cv2.LINE_AA)
    return img


def render_depth(values: np.ndarray, head: np.ndarray) -> np.ndarray:
    """uint16 depth in mm (120, 160): an ellipsoid face at ~600 mm, nose forward, mouth cavity when open."""
    w, h = DEPTH_SIZE
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float32)
    cx = w / 2 + head[1] * 1.5 + head[3]
    cy = h / 2 + head[0] * 1.5 + head[4]
    nx, ny = (xs - cx) / 48, (ys - cy) / 58
    r2 = nx ** 2 + ny ** 2
    base = 600.0 + float(head[5]) * 2
    depth = np.where(r2 < 1, base - 60 * np.sqrt(np.clip(1 - r2, 0, 1)), 0.0)
    depth -= 25 * np.exp(-((xs - cx) ** 2 + (ys - cy + 2) ** 2) / 30)  # nose
    half_w, half_h = mouth_shape(values)
    mx, my = cx, cy + 25 + 5 * _v(values, "JawOpen")
    mouth = ((xs - mx) / max(half_w * 96, 1)) ** 2 + ((ys - my) / max(half_h * 116, 0.5)) ** 2 < 1
    depth = np.where(mouth & (depth > 0), depth + 30, depth)
    return np.round(depth).astype(np.uint16)
