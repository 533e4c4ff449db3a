"""Lane geometry of a SUMO network: lanes as polylines and fast point-to-lane queries.

Everything here is in network coordinates (metres, the net's offset already applied); nothing
here reads files or knows about SUMO's processes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Lane:
    id: str
    edge_id: str
    index: int  # among the edge's drivable lanes, 0 the rightmost (SUMO's index skips sidewalks too)
    width: float
    shape: np.ndarray  # (n, 2) centre line in network coordinates
    internal: bool
    sumo_index: int = -1  # the lane's index in the net file

    @property
    def length(self) -> float:
        return float(np.sum(np.linalg.norm(np.diff(self.shape, axis=0), axis=1)))


@dataclass(frozen=True)
class LanePoint:
    """Where a point lies relative to a lane: ``offset`` is lateral, positive to the left."""

    lane_id: str
    edge_id: str
    lane_index: int
    offset: float
    s: float
    heading: float  # radians CCW from +x, the lane's direction at s
    width: float


def offset_polyline(shape: np.ndarray, d: float) -> np.ndarray:
    """The polyline shifted sideways by ``d`` (positive = left of the driving direction)."""
    seg = np.diff(shape, axis=0)
    seg_n = seg / np.maximum(np.linalg.norm(seg, axis=1, keepdims=True), 1e-12)
    normals = np.stack([-seg_n[:, 1], seg_n[:, 0]], axis=1)
    vertex_n = np.empty_like(shape)
    vertex_n[0], vertex_n[-1] = normals[0], normals[-1]
    if len(shape) > 2:
        mid = normals[:-1] + normals[1:]
        mid /= np.maximum(np.linalg.norm(mid, axis=1, keepdims=True), 1e-12)
        # miter length so the offset stays parallel to both segments
        cos_half = np.clip(np.sum(mid * normals[1:], axis=1, keepdims=True), 0.3, 1.0)
        vertex_n[1:-1] = mid / cos_half
    return shape + d * vertex_n


class LaneGeometry:
    """All lanes of a net as one array of segments, for fast point-to-lane queries."""

    def __init__(self, lanes: dict[str, Lane]):
        self.lanes = lanes
        a, b, lane_of, s0 = [], [], [], []
        self._lane_ids = list(lanes)
        for k, lane in enumerate(lanes.values()):
            pts = lane.shape
            seg_len = np.linalg.norm(np.diff(pts, axis=0), axis=1)
            cum = np.concatenate([[0.0], np.cumsum(seg_len)])
            a.append(pts[:-1])
            b.append(pts[1:])
            lane_of.append(np.full(len(pts) - 1, k))
            s0.append(cum[:-1])
        self._a = np.concatenate(a)
        self._d = np.concatenate(b) - self._a
        self._len2 = np.maximum(np.sum(self._d**2, axis=1), 1e-12)
        self._lane_of = np.concatenate(lane_of)
        self._s0 = np.concatenate(s0)
        self._half_w = np.array([lanes[i].width / 2 for i in self._lane_ids])[self._lane_of]
        self._internal = np.array([lanes[i].internal for i in self._lane_ids])[self._lane_of]
        all_pts = np.concatenate([lane.shape for lane in lanes.values()])
        pad = max(lane.width for lane in lanes.values())
        self.bounds = (*(all_pts.min(axis=0) - pad), *(all_pts.max(axis=0) + pad))
        by_edge: dict[str, list[Lane]] = {}
        for lane in lanes.values():
            by_edge.setdefault(lane.edge_id, []).append(lane)
        self.edges = {e: sorted(v, key=lambda ln: ln.index) for e, v in by_edge.items()}
        self._build_grid()

    def locate(self, x: float, y: float, margin: float = 0.0) -> LanePoint | None:
        """The lane under (x, y), or None when the point is off every lane (by more than margin).

        Normal lanes win over junction-internal ones where both cover the point. Only the segments
        registered in the point's grid cell are measured (plain Python: a few per cell); a margin
        beyond the grid's reach falls back to all segments.
        """
        if margin > self._grid_reach:
            return self._locate_all(x, y, margin)
        best = None
        for k in self._grid.get((math.floor(x / self._cell), math.floor(y / self._cell)), ()):
            ax, ay, dx, dy, len2, half_w, internal = self._seg[k]
            t = min(max(((x - ax) * dx + (y - ay) * dy) / len2, 0.0), 1.0)
            ex, ey = x - (ax + t * dx), y - (ay + t * dy)
            dist = math.sqrt(ex * ex + ey * ey)
            if dist <= half_w + margin:
                score = dist / half_w + 2.0 * internal
                if best is None or score < best[0]:
                    best = (score, k, t, dist)
        if best is None:
            return None
        return self._lane_point(best[1], best[2], best[3], x, y)

    def _locate_all(self, x: float, y: float, margin: float) -> LanePoint | None:
        p = np.array([x, y])
        t = np.clip(np.sum((p - self._a) * self._d, axis=1) / self._len2, 0.0, 1.0)
        dist = np.linalg.norm(p - (self._a + t[:, None] * self._d), axis=1)
        inside = dist <= self._half_w + margin
        if not inside.any():
            return None
        k = int(np.argmin(np.where(inside, dist / self._half_w + 2.0 * self._internal, np.inf)))
        return self._lane_point(k, float(t[k]), float(dist[k]), x, y)

    def _lane_point(self, k: int, t: float, dist: float, x: float, y: float) -> LanePoint:
        ax, ay, dx, dy, len2, _, _ = self._seg[k]
        cross = dx * (y - ay) - dy * (x - ax)
        lane = self.lanes[self._lane_ids[self._lane_of[k]]]
        return LanePoint(
            lane_id=lane.id,
            edge_id=lane.edge_id,
            lane_index=lane.index,
            offset=math.copysign(dist, cross),
            s=float(self._s0[k]) + t * math.sqrt(len2),
            heading=math.atan2(dy, dx),
            width=lane.width,
        )

    def _build_grid(self, reach: float = 0.2) -> None:
        """Register every segment in the grid cells its lane area (plus ``reach``) overlaps."""
        self._seg = [(float(a[0]), float(a[1]), float(d[0]), float(d[1]), float(l2), float(h), float(i))
                     for a, d, l2, h, i in zip(self._a, self._d, self._len2, self._half_w, self._internal, strict=True)]
        self._grid_reach = reach
        self._cell = cell = max(0.25, 2 * float(self._half_w.max()) + 2 * reach)
        grid: dict[tuple[int, int], list[int]] = {}
        for k, (ax, ay, dx, dy, _, h, _) in enumerate(self._seg):
            pad = h + reach
            x0, x1 = min(ax, ax + dx) - pad, max(ax, ax + dx) + pad
            y0, y1 = min(ay, ay + dy) - pad, max(ay, ay + dy) + pad
            for i in range(math.floor(x0 / cell), math.floor(x1 / cell) + 1):
                for j in range(math.floor(y0 / cell), math.floor(y1 / cell) + 1):
                    grid.setdefault((i, j), []).append(k)
        self._grid = grid

    def pose_at(self, lane_id: str, s: float, offset: float = 0.0) -> tuple[float, float, float]:
        """(x, y, heading) at distance ``s`` along a lane, shifted ``offset`` to the left."""
        pts = self.lanes[lane_id].shape
        seg = np.diff(pts, axis=0)
        seg_len = np.linalg.norm(seg, axis=1)
        cum = np.concatenate([[0.0], np.cumsum(seg_len)])
        s = float(np.clip(s, 0.0, cum[-1]))
        k = int(min(np.searchsorted(cum, s, side="right") - 1, len(seg) - 1))
        u = seg[k] / max(seg_len[k], 1e-12)
        x, y = pts[k] + u * (s - cum[k])
        return float(x - u[1] * offset), float(y + u[0] * offset), math.atan2(u[1], u[0])

    def project(self, lane_id: str, x: float, y: float) -> tuple[float, float, float]:
        """(s, offset, heading) of the point (x, y) projected on one lane's centre line."""
        pts = self.lanes[lane_id].shape
        a, d = pts[:-1], np.diff(pts, axis=0)
        len2 = np.maximum(np.sum(d**2, axis=1), 1e-12)
        p = np.array([x, y])
        t = np.clip(np.sum((p - a) * d, axis=1) / len2, 0.0, 1.0)
        dist = np.linalg.norm(p - (a + t[:, None] * d), axis=1)
        k = int(np.argmin(dist))
        cross = d[k, 0] * (y - a[k, 1]) - d[k, 1] * (x - a[k, 0])
        s0 = float(np.sum(np.sqrt(len2[:k])))
        return s0 + float(t[k] * math.sqrt(len2[k])), float(math.copysign(dist[k], cross)), math.atan2(d[k, 1], d[k, 0])

    def from_sumo_index(self, edge_id: str, sumo_index: int) -> Lane | None:
        """The drivable lane SUMO numbers ``sumo_index`` on the edge (None: none, or a sidewalk)."""
        return next((ln for ln in self.edges.get(edge_id, []) if ln.sumo_index == sumo_index), None)

    def lane_on_edge(self, edge_id: str, index: int) -> Lane | None:
        lanes = self.edges.get(edge_id, [])
        return lanes[index] if 0 <= index < len(lanes) else None

    def neighbour(self, lane_id: str, direction: int) -> Lane | None:
        """The lane left (+1) or right (-1) of ``lane_id`` on the same edge, if any."""
        lane = self.lanes[lane_id]
        siblings = self.edges[lane.edge_id]
        j = lane.index + direction
        return siblings[j] if 0 <= j < len(siblings) else None
