"""The road as a picture: asphalt and lane markings drawn from the SUMO lane geometry of any net.

One image serves twice: as the texture of the ground the robots' cameras see, and as the
background of the bird's-eye render. Pure numpy/OpenCV; no simulator here.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from hero_sumo.sim.geometry import LaneGeometry, offset_polyline

GRASS = (96, 128, 84)
ASPHALT = (58, 58, 62)
JUNCTION = (66, 66, 70)
MARKING = (235, 235, 235)


@dataclass(frozen=True)
class RoadImage:
    """An RGB image of the road and the map from network coordinates to its pixels."""

    image: np.ndarray  # (H, W, 3) uint8
    x_min: float
    y_max: float
    ppm: float  # pixels per metre

    @property
    def size_m(self) -> tuple[float, float]:
        h, w = self.image.shape[:2]
        return w / self.ppm, h / self.ppm

    def to_px(self, xy: np.ndarray) -> np.ndarray:
        xy = np.asarray(xy, dtype=float)
        return np.stack([(xy[..., 0] - self.x_min) * self.ppm, (self.y_max - xy[..., 1]) * self.ppm], axis=-1)


def _dashes(shape: np.ndarray, on: float, off: float) -> list[np.ndarray]:
    """Split a polyline into dash pieces ``on`` long separated by ``off``."""
    seg_len = np.linalg.norm(np.diff(shape, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg_len)])
    pieces = []
    s = 0.0
    while s < cum[-1]:
        e = min(s + on, cum[-1])
        ss = np.concatenate([[s], cum[(cum > s) & (cum < e)], [e]])
        pieces.append(np.stack([np.interp(ss, cum, shape[:, 0]), np.interp(ss, cum, shape[:, 1])], axis=1))
        s = e + off
    return pieces


def draw_road(
    geometry: LaneGeometry,
    ppm: float = 200.0,
    max_px: int = 4096,
    margin: float = 1.0,
    marking_width: float = 0.02,
    dash: tuple[float, float] = (0.10, 0.10),
) -> RoadImage:
    """Asphalt for every lane; solid edge lines and dashed lines between lanes of one edge.

    ``ppm`` is lowered when the net is large so the image stays within ``max_px`` pixels a side.
    """
    x0, y0, x1, y1 = geometry.bounds
    x0, y0, x1, y1 = x0 - margin, y0 - margin, x1 + margin, y1 + margin
    ppm = min(ppm, max_px / max(x1 - x0, y1 - y0))
    w, h = int(np.ceil((x1 - x0) * ppm)), int(np.ceil((y1 - y0) * ppm))
    road = RoadImage(np.empty((h, w, 3), np.uint8), x0, y1, ppm)
    img = road.image
    img[:] = GRASS

    def poly(shape, color, width_m):
        pts = np.round(road.to_px(shape) * 16).astype(np.int32)  # 4 fractional bits
        cv2.polylines(img, [pts], False, color, max(1, int(round(width_m * ppm))), cv2.LINE_AA, shift=4)

    for lane in sorted(geometry.lanes.values(), key=lambda ln: not ln.internal):  # junctions below lanes
        outline = np.concatenate([offset_polyline(lane.shape, lane.width / 2), offset_polyline(lane.shape, -lane.width / 2)[::-1]])
        pts = np.round(road.to_px(outline) * 16).astype(np.int32)
        cv2.fillPoly(img, [pts], JUNCTION if lane.internal else ASPHALT, cv2.LINE_AA, shift=4)
    for edge_lanes in geometry.edges.values():
        if edge_lanes[0].internal:
            continue
        right, left = edge_lanes[0], edge_lanes[-1]
        inset = marking_width
        poly(offset_polyline(right.shape, -right.width / 2 + inset), MARKING, marking_width)
        poly(offset_polyline(left.shape, left.width / 2 - inset), MARKING, marking_width)
        for lane in edge_lanes[1:]:
            for piece in _dashes(offset_polyline(lane.shape, -lane.width / 2), *dash):
                poly(piece, MARKING, marking_width)
    return road
