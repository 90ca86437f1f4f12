"""The ``rgb_array`` picture of an episode, drawn with numpy alone (no plotting library is a dependency of the
package): three panels over the whole cycle's time axis, so the picture fills in as the episode goes on.

1. speed [m/s]: the cycle's reference (grey) and the vehicle's speed (blue), 0 at the bottom, the cycle's top speed
   times 1.1 at the top;
2. SOC: the battery's state of charge (green) between the SOC window's edges (bottom and top of the panel), with the
   initial SOC as a grey line;
3. torques [N.m]: the engine's (red) and the EM's (blue) applied torques, from -torque_ref to +torque_ref, with the
   zero line in grey.
"""

from __future__ import annotations

import numpy as np

HEIGHT = 480
WIDTH = 640
_MARGIN = 8
_GAP = 8
_PANELS = 3

WHITE = (255, 255, 255)
FRAME = (160, 160, 160)
GREY = (190, 190, 190)
BLUE = (31, 119, 180)
GREEN = (44, 160, 44)
RED = (214, 39, 40)


def _panel_rows():
    h = (HEIGHT - 2 * _MARGIN - (_PANELS - 1) * _GAP) // _PANELS
    return [(_MARGIN + i * (h + _GAP), _MARGIN + i * (h + _GAP) + h) for i in range(_PANELS)]


def _polyline(img, top, bottom, cols, values, lo, hi, color):
    """Draws values (one per column in ``cols``) scaled so that lo is the panel's bottom row and hi its top, each
    sample joined to the one before by a vertical span in its column."""
    if len(values) == 0:
        return
    h = bottom - top - 1
    y = (np.clip((np.asarray(values, dtype=np.float64) - lo) / (hi - lo), 0.0, 1.0) * h).round().astype(np.intp)
    y = bottom - 1 - y
    prev = np.concatenate([y[:1], y[:-1]])
    y0, y1 = np.minimum(y, prev), np.maximum(y, prev)
    rows = np.arange(top, bottom)[:, None]
    mask = (rows >= y0[None, :]) & (rows <= y1[None, :])
    r, c = np.nonzero(mask)
    img[top + r, cols[c]] = color


def _frame(img, top, bottom, left, right):
    img[top, left:right] = FRAME
    img[bottom - 1, left:right] = FRAME
    img[top:bottom, left] = FRAME
    img[top:bottom, right - 1] = FRAME


def draw(history: dict, reference: np.ndarray, soc_window, soc_init: float, torque_ref: float) -> np.ndarray:
    """The picture (HEIGHT x WIDTH x 3, uint8) of the episode so far. ``history`` holds equal-length lists
    ``speed``, ``soc``, ``engine_torque``, ``em_torque`` from the reset on; ``reference`` the cycle's speed at every
    communication point."""
    img = np.empty((HEIGHT, WIDTH, 3), dtype=np.uint8)
    img[:] = WHITE
    left, right = _MARGIN, WIDTH - _MARGIN
    points = len(reference)
    all_cols = np.round(np.linspace(left + 1, right - 2, points)).astype(np.intp)
    n = len(history["speed"])
    cols = all_cols[:n]
    (t0, b0), (t1, b1), (t2, b2) = _panel_rows()
    for top, bottom in _panel_rows():
        _frame(img, top, bottom, left, right)
    vmax = max(float(np.max(reference)), 1.0) * 1.1
    _polyline(img, t0, b0, all_cols, reference, 0.0, vmax, GREY)
    _polyline(img, t0, b0, cols, history["speed"], 0.0, vmax, BLUE)
    lo, hi = soc_window
    _polyline(img, t1, b1, all_cols, np.full(points, soc_init), lo, hi, GREY)
    _polyline(img, t1, b1, cols, history["soc"], lo, hi, GREEN)
    _polyline(img, t2, b2, all_cols, np.zeros(points), -torque_ref, torque_ref, GREY)
    _polyline(img, t2, b2, cols, history["engine_torque"], -torque_ref, torque_ref, RED)
    _polyline(img, t2, b2, cols, history["em_torque"], -torque_ref, torque_ref, BLUE)
    return img
