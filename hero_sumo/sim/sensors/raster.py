"""The first-person camera image rasterised with numpy and OpenCV from the Bullet scene."""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from hero_sumo.sim.sensors.camera import CameraConfig

# ------------------------------------------------------------------------------------------------
# The same first-person image, rasterised with numpy and OpenCV from the Bullet scene.
#
# TinyRenderer (pybullet's CPU renderer) shades every fragment with a fixed light:
#   c = int(albedo * (ambient + diffuse * max(0, n.l) + specular * max(0, r_z)^2)),  r = 2 (n.l) n - l
# with l = normalize(-50, 30, 100) (z up), ambient 0.6, diffuse 0.35, specular 0.05, white clear
# colour, and samples textures at integer pixel positions (nearest texel, floor). The ground of
# our scene is a plane, so its image is an exact per-pixel ray-plane intersection; the robots and
# SUMO's cars are convex boxes (plus small cylinders and a sphere), drawn far to near as flat-shaded
# polygons. What differs from TinyRenderer (measured by tests/sim/test_sensors.py): polygon edges by
# up to a pixel, the wheels and the caster drawn as one flat silhouette each, and polygons of
# touching parts ordered by their centres' depth instead of a z-buffer.

TINY_LIGHT = np.array([-50.0, 30.0, 100.0]) / np.linalg.norm([-50.0, 30.0, 100.0])
TINY_AMBIENT, TINY_DIFFUSE, TINY_SPECULAR, TINY_SHININESS = 0.6, 0.35, 0.05, 2.0
# Wheels and casters are drawn as one silhouette each, lit as a side seen from any direction:
# the mean of TinyRenderer's factor over horizontal normals (ambient + diffuse |l_xy| / pi).
HULL_SHADE = TINY_AMBIENT + TINY_DIFFUSE * float(np.linalg.norm(TINY_LIGHT[:2])) / math.pi


def tiny_shade_factor(normal: np.ndarray) -> np.ndarray:
    """TinyRenderer's light factor for unit normals (..., 3) in world coordinates (for unit n and
    l the reflection r = 2 (n.l) n - l is a unit vector already)."""
    n = np.asarray(normal, dtype=np.float64)
    nl = n @ TINY_LIGHT
    r_z = 2.0 * nl * n[..., 2] - TINY_LIGHT[2]
    return TINY_AMBIENT + TINY_DIFFUSE * np.maximum(nl, 0.0) + TINY_SPECULAR * np.maximum(r_z, 0.0) ** TINY_SHININESS


def tiny_albedo(rgba) -> np.ndarray:
    """A visual's colour as TinyRenderer stores it: white texel times rgba, truncated to bytes."""
    return np.floor(255 * np.asarray(rgba, np.float32)[:3]).astype(np.float64)


def _shade(albedo: np.ndarray, factor) -> tuple[int, int, int]:
    return tuple(int(v) for v in np.minimum(np.floor(albedo * factor), 255))


@dataclass(frozen=True)
class GroundView:
    """The ground as Bullet holds it: the road picture on a horizontal quad, grass around it."""

    texture: np.ndarray  # (H, W, 3) uint8, row 0 at the quad's +y edge
    x0: float  # Bullet coordinates of the quad's (-x, -y) corner
    y0: float
    ppm: float  # texels per metre
    z: float  # height of the road quad
    grass_rgba: tuple[float, float, float, float]
    grass_half: float  # the grass box's half extent around the origin


@dataclass
class SceneParts:
    """The visual shapes of the robots and SUMO's cars at one instant, as arrays (one row a part).
    ``layout`` changes whenever a body is added or removed; the rows' static facts (body, kind,
    dims, rgba) stay the same while it does."""

    layout: int
    body: np.ndarray  # (P,) Bullet body id
    kind: np.ndarray  # (P,) 0 box, 1 cylinder (axis local z), 2 sphere
    rotation: np.ndarray  # (P, 3, 3) local -> world
    position: np.ndarray  # (P, 3)
    dims: np.ndarray  # (P, 3) box: full extents; cylinder: (length, radius, 0); sphere: (radius, 0, 0)
    rgba: np.ndarray  # (P, 4)

    def __len__(self) -> int:
        return len(self.body)


_BOX_FACES = np.array([  # corner indices (x, y, z bits) of each face; its outward normal below
    (0, 2, 6, 4), (1, 5, 7, 3), (0, 4, 5, 1), (2, 3, 7, 6), (0, 1, 3, 2), (4, 6, 7, 5)])
_BOX_NORMALS = np.array([(-1, 0, 0), (1, 0, 0), (0, -1, 0), (0, 1, 0), (0, 0, -1), (0, 0, 1)], float)
_BOX_CORNERS = np.array([[(i >> 0) & 1, (i >> 1) & 1, (i >> 2) & 1] for i in range(8)], float) - 0.5


def _hull_points(kind: int, dims) -> np.ndarray:
    """Local surface points of a cylinder (axis z) or sphere: their projection's convex hull is the
    part's silhouette (an octagonal prism, an octagonal bicone)."""
    a = np.linspace(0, 2 * np.pi, 8, endpoint=False)
    if kind == 1:
        length, r = dims[0], dims[1]
        ring = np.stack([r * np.cos(a), r * np.sin(a)], 1)
        return np.concatenate([np.c_[ring, np.full(8, -length / 2)], np.c_[ring, np.full(8, length / 2)]])
    r = dims[0]
    return np.concatenate([[[0, 0, r], [0, 0, -r]], np.stack([r * np.cos(a), r * np.sin(a), np.zeros(8)], 1)])


# The scenes whose parts are culled before any geometry (RasterCamera._in_sight): in a scene of a
# few robots (5 parts each) the draw's own test is cheaper than a separate pass and a layout made
# again whenever a part comes into or leaves the view (3 robots: the images 8% slower with it).
CULL_FROM_PARTS = 40


class _Layout:
    """What stays the same while the bodies do: which parts are boxes and which are hulls, their
    local geometry, colours and reach; the order points are laid out in."""

    def __init__(self, parts: SceneParts):
        is_box = parts.kind == 0
        self.boxes = np.nonzero(is_box)[0]
        nb = self.n_boxes = len(self.boxes)
        dims = parts.dims[self.boxes]
        self.box_local = _BOX_CORNERS[None] * dims[:, None, :]  # (B, 8, 3)
        albedo = np.floor(255 * parts.rgba[:, :3].astype(np.float32)).astype(np.float64)  # as TinyRenderer stores it
        self.box_albedo = albedo[self.boxes]
        reach, order = [np.linalg.norm(dims, axis=1) / 2], [self.boxes]
        self.groups = []  # (members, local points)
        self.hull_slices = []
        start = 8 * nb
        groups: dict[tuple, list[int]] = {}
        for i in np.nonzero(~is_box)[0].tolist():
            groups.setdefault((int(parts.kind[i]), tuple(parts.dims[i])), []).append(i)
        for key, members in groups.items():  # the parts of one shape (a robot's wheels, ...) at once
            local = _hull_points(*key)
            k = len(local)
            self.groups.append((np.array(members), local))
            self.hull_slices.extend((start + j * k, start + (j + 1) * k) for j in range(len(members)))
            start += k * len(members)
            reach.append(np.full(len(members), float(np.abs(local).max()) * 1.8))
            order.append(np.array(members))
        order = np.concatenate(order)
        hulls = order[nb:]
        self.hull_colour = np.minimum(np.floor(albedo[hulls] * HULL_SHADE), 255).astype(np.uint8)  # (hulls, 3)
        self.order, self.n_points = order, start
        self.reach = np.concatenate(reach)
        self.body = parts.body[order]


class _Scene:
    """World geometry of one instant, shared by every camera: all points in one array (the boxes'
    corners, the hulls' points, then every part's centre), the boxes' face normals and colours."""

    def __init__(self, parts: SceneParts, layout: _Layout):
        self.layout = lay = layout
        rot, pos = parts.rotation[lay.boxes], parts.position[lay.boxes]
        corners = pos[:, None, :] + lay.box_local @ rot.transpose(0, 2, 1)  # (B, 8, 3)
        self.normals = _BOX_NORMALS[None] @ rot.transpose(0, 2, 1)  # (B, 6, 3)
        shade = np.minimum(np.floor(lay.box_albedo[:, None, :] * tiny_shade_factor(self.normals)[..., None]), 255)
        self.colours = shade.astype(np.uint8)  # (B, 6, 3) RGB
        self.face_anchor = corners[:, _BOX_FACES[:, 0]]  # (B, 6, 3): a corner of every face
        points = [corners.reshape(-1, 3)]
        for members, local in lay.groups:
            points.append((parts.position[members, None, :] + local[None] @ parts.rotation[members].transpose(0, 2, 1)).reshape(-1, 3))
        points.append(parts.position[lay.order])
        self.points = np.concatenate(points)


def paint_polygons(images: np.ndarray, polys: list, colours: list, cams: list) -> None:
    """Paint convex polygons into ``images`` (n, H, W, 3), TinyRenderer's coverage rule: a pixel is
    painted when its sample point (its integer (col, row)) lies inside the polygon, boundary
    included (TinyRenderer keeps barycentric coordinates >= 0). OpenCV's fillConvexPoly also paints
    the pixels its edges cross, which made small objects a quarter larger at 32x32.

    ``polys[j]`` (k_j, 2) of (col, row) goes on image ``cams[j]``; within one image a later polygon
    covers an earlier one (painter's order). All polygons are rasterised at once: per polygon and
    row, each edge bounds the columns inside from one side; the spans between the bounds are then
    expanded to their pixels, and each pixel takes the colour of the last polygon covering it."""
    if not polys or max(len(p) for p in polys) < 3:
        return
    pts, lens = _padded([np.asarray(p, np.float64).reshape(1, -1, 2) for p in polys])
    _paint(images, pts, lens, np.asarray(colours, np.uint8).reshape(-1, 3), np.asarray(cams, np.intp))


def _padded(blocks: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Blocks of polygons (m, V, 2), V per block, as one array (T, max V, 2), each polygon padded by
    repeating its last vertex (a zero edge bounds nothing), and their lengths (T,)."""
    lens = np.concatenate([np.full(len(b), b.shape[1], int) for b in blocks])
    pts = np.zeros((len(lens), int(lens.max()), 2))
    t = 0
    for b in blocks:
        if len(b) and b.shape[1]:  # a block with no polygon may be wider than every polygon there is
            pts[t : t + len(b), : b.shape[1]], pts[t : t + len(b), b.shape[1]:] = b, b[:, -1:]
        t += len(b)
    return pts, lens


def _paint(images: np.ndarray, pts: np.ndarray, lens: np.ndarray, colours: np.ndarray, cams: np.ndarray) -> None:
    """:func:`paint_polygons` of polygons padded to one length: ``pts`` (T, V, 2), each padded by
    repeating its last vertex, ``lens`` (T,) their true lengths, ``colours`` (T, 3), ``cams`` (T,)."""
    h, w = images.shape[1:3]
    nxt = np.roll(pts, -1, axis=1)
    area = np.sum(pts[..., 0] * nxt[..., 1] - nxt[..., 0] * pts[..., 1], axis=1)
    keep = np.flatnonzero((np.abs(area) > 1e-9) & (lens >= 3))  # an edge-on face covers nothing
    if not len(keep):
        return
    pts, nxt = pts[keep], nxt[keep]
    sign = np.where(area[keep] > 0, 1.0, -1.0)[:, None]
    e = nxt - pts  # (T, V, 2) edges
    # the rows each polygon can cover (a margin past its extent: those rows come out empty)
    top = np.maximum(np.ceil(pts[..., 1].min(1) - 1e-6), 0).astype(np.intp)
    bottom = np.minimum(np.floor(pts[..., 1].max(1) + 1e-6), h - 1).astype(np.intp)
    count = np.maximum(bottom - top + 1, 0)
    if not count.sum():
        return
    t = np.repeat(np.arange(len(keep)), count)  # one (polygon, row) pair per row it can cover
    y = (np.arange(len(t)) - np.repeat(np.cumsum(count) - count, count) + top[t]).astype(np.float64)
    # inside: sign (ex (y - py) - ey (x - px)) >= 0  <=>  a x >= c, with a = -sign ey, c = a px + sign ex (py - y)
    a = (-sign * e[..., 1])[t]  # (pairs, V)
    c = a * pts[t, :, 0] + (sign * e[..., 0])[t] * (pts[t, :, 1] - y[:, None]) - 1e-9
    with np.errstate(divide="ignore", invalid="ignore"):
        bound = c / a
    lo = np.ceil(np.where(a > 1e-12, bound, -np.inf).max(1) - 1e-9)  # (pairs,) first column inside
    hi = np.floor(np.where(a < -1e-12, bound, np.inf).min(1) + 1e-9)  # last column inside
    flat = (np.abs(a) <= 1e-12) & (c > 0)  # an edge along the row that leaves this row outside
    hi[flat.any(1)] = -1
    lo, hi = np.maximum(lo, 0), np.minimum(hi, w - 1)
    span = np.flatnonzero(lo <= hi)  # every nonempty span, polygon by polygon: painter's order
    if not len(span):
        return
    start = lo[span].astype(np.intp)
    length = hi[span].astype(np.intp) + 1 - start
    which = keep[t[span]]
    rows = y[span].astype(np.intp)
    # every painted pixel of every span at once; a pixel takes the colour of the last polygon that
    # covers it, the highest index among its spans (the order the polygons are given in)
    first = (cams[which] * h + rows) * w + start  # each span's first pixel, flat
    ends = np.cumsum(length)
    pixel = np.repeat(first - (ends - length), length) + np.arange(ends[-1])
    last = np.full(images.shape[0] * h * w, -1, np.intp)
    np.maximum.at(last, pixel, np.repeat(which, length))
    painted = np.flatnonzero(last >= 0)
    images.reshape(-1, 3)[painted] = colours[last[painted]]


class RasterCamera:
    """First-person RGB images of the Bullet scene, TinyRenderer's look at a fraction of its cost.

    ``render_many`` draws every camera of a control step in one call: the ground of all of them
    in one vectorised pass, then each camera's bodies as polygons (:func:`paint_polygons`), from one
    snapshot of the bodies' world geometry shared by all cameras.

    The ground is exact per pixel: the camera rolls and pitches with nothing (it is placed from the
    robot's x, y and yaw, as the TinyRenderer camera is), so a pixel's ray meets the ground at a
    distance that depends on its row only, and at a lateral offset proportional to its column.
    """

    def __init__(self, ground: GroundView, config: CameraConfig = CameraConfig()):
        self.ground = g = ground
        self.config = c = config
        cp, sp = math.cos(math.radians(c.pitch)), math.sin(math.radians(c.pitch))
        fy = 1.0 / math.tan(math.radians(c.fov) / 2)
        fx = fy / (c.width / c.height)
        self._fx, self._fy, self._cp, self._sp = fx, fy, cp, sp
        self._view_x, self._view_y = 1.05 / fx, 1.05 / fy  # half-width of the view per metre of depth, with a margin
        # screen x = W/2 (fx x/d + 1), y = H/2 (fy y/d + 1) (y up); image row = H - 1 - y
        self._pix_scale = np.array([c.width / 2 * fx, -c.height / 2 * fy])
        self._pix_offset = np.array([c.width / 2, c.height - 1 - c.height / 2])
        # TinyRenderer samples at integer screen points (x right, y up); image row 0 is the top.
        a = (2.0 * np.arange(c.width) / c.width - 1.0) / fx  # ray component along the camera's right
        b = (2.0 * (c.height - 1 - np.arange(c.height)) / c.height - 1.0) / fy  # ... along its up
        # in the robot's heading frame (ahead h, left l, up z): d = (b sp + cp) h - a l + (b cp - sp) z
        dz = b * cp - sp
        down = dz < -1e-12
        t = np.where(down, (g.z - c.mount_z) / np.where(down, dz, -1.0), np.inf)  # = depth along the view axis
        rows = np.nonzero(down & (t <= c.far))[0]  # TinyRenderer's depth buffer starts at the far plane
        assert not len(rows) or np.array_equal(rows, np.arange(rows[0], rows[-1] + 1)), "the ground's rows are one band"
        self._rows = slice(int(rows[0]), int(rows[-1]) + 1) if len(rows) else slice(0, 0)  # the image rows that see the ground
        self._ahead = (c.mount_x + t[rows] * (b[rows] * sp + cp)) * g.ppm  # texels ahead of the robot's centre
        self._left = (-t[rows, None] * a[None, :]) * g.ppm  # (R, W) texels to its left
        up = tiny_shade_factor(np.array([0.0, 0.0, 1.0]))
        texture = np.minimum(np.floor(g.texture.astype(np.float32) * np.float32(up)), 255).astype(np.uint8)
        grass = _shade(tiny_albedo(g.grass_rgba), up)
        self._tex_hw = texture.shape[:2]
        self._grass_index = texture.shape[0] * texture.shape[1]  # lookup table: texels, grass, background
        self._palette = np.concatenate([texture.reshape(-1, 3), np.array([grass, (255, 255, 255)], np.uint8)])
        self._layout: _Layout | None = None
        self._layout_id: tuple | None = None  # what the layout was made for: the snapshot's layout and the parts in sight

    def _bases(self, p: np.ndarray) -> np.ndarray:
        """(n, 4, 3): eye, right, up and forward of each camera, from the robots' (x, y, yaw) (n, 3)."""
        c = self.config
        cy, sy = np.cos(p[:, 2]), np.sin(p[:, 2])
        out = np.zeros((len(p), 4, 3))
        out[:, 0, 0], out[:, 0, 1], out[:, 0, 2] = p[:, 0] + c.mount_x * cy, p[:, 1] + c.mount_x * sy, c.mount_z
        out[:, 1, 0], out[:, 1, 1] = sy, -cy  # right = forward x up: the heading turned a quarter clockwise
        out[:, 2, 0], out[:, 2, 1], out[:, 2, 2] = cy * self._sp, sy * self._sp, self._cp  # up
        out[:, 3, 0], out[:, 3, 1], out[:, 3, 2] = cy * self._cp, sy * self._cp, -self._sp  # forward
        return out

    def render(self, pose, parts: SceneParts | None = None) -> np.ndarray:
        return self.render_many([pose], parts)[0]

    def render_many(self, poses, parts: SceneParts | None = None, own: list[int] | None = None) -> np.ndarray:
        """(len(poses), height, width, 3) uint8 images; ``own[k]`` is the body camera k sits on."""
        c, g = self.config, self.ground
        n = len(poses)
        images = np.empty((n, c.height, c.width, 3), np.uint8)
        images[:] = 255
        if n == 0:
            return images
        p = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
        cy, sy = np.cos(p[:, 2])[:, None, None], np.sin(p[:, 2])[:, None, None]
        th, tw = self._tex_hw
        c0 = ((p[:, 0] - g.x0) * g.ppm)[:, None, None]
        r0 = ((p[:, 1] - g.y0) * g.ppm)[:, None, None]
        ahead, left = self._ahead[None, :, None], self._left[None]
        col = np.floor(c0 + ahead * cy - left * sy)  # (n, R, W) texel column ...
        row = np.floor(r0 + ahead * sy + left * cy)  # ... and texel row counted from the quad's -y edge
        ci, ri = col.astype(np.intp), row.astype(np.intp)
        inside = (ci >= 0) & (ci < tw) & (ri >= 0) & (ri < th)
        index = (th - 1 - ri) * tw + ci
        index[~inside] = self._grass_index
        if np.abs(p[:, :2]).max() > g.grass_half - c.far - c.mount_x - 1.0:  # the grass box's edge may be in view
            x = (col / g.ppm + g.x0)
            y = (row / g.ppm + g.y0)
            index[~inside & ((np.abs(x) > g.grass_half) | (np.abs(y) > g.grass_half))] = self._grass_index + 1
        np.take(self._palette, index, axis=0, out=images[:, self._rows], mode="clip")  # every index is in the palette
        if parts is not None and len(parts):
            bases = self._bases(p)
            parts, key = self._in_sight(parts, bases)
            if len(parts):
                if self._layout is None or self._layout_id != key:
                    self._layout, self._layout_id = _Layout(parts), key
                self._draw_bodies(images, _Scene(parts, self._layout), bases, own)
        return images

    def _in_view(self, centre: np.ndarray, reach: np.ndarray) -> np.ndarray:
        """(k, parts): whether a part whose centre is at ``centre`` (k, parts, 3) in camera
        coordinates (right, up, depth) may show within ``reach`` of it: in front of the lens,
        before the far plane and within the view."""
        c = self.config
        x, y, z = centre[..., 0], centre[..., 1], centre[..., 2]
        zr = z + reach
        return ((zr > c.near) & (z - reach <= c.far) & (np.abs(x) - reach <= zr * self._view_x)
                & (np.abs(y) - reach <= zr * self._view_y))

    def _in_sight(self, parts: SceneParts, bases: np.ndarray) -> tuple[SceneParts, tuple]:
        """The parts some camera may see, in their order, and a key of that choice. The test is
        :meth:`_draw_bodies`' own (the part's centre in front of the lens, before the far plane and
        within the view, by its reach), with a reach at least twice each part's there, so no part
        the camera draws is left out (tests/sim/test_cosim_scale.py), and a road's traffic out of
        sight costs no geometry. Scenes of fewer than ``CULL_FROM_PARTS`` parts are kept whole."""
        if len(parts) < CULL_FROM_PARTS:
            return parts, (parts.layout, None)
        reach = 2 * np.linalg.norm(parts.dims, axis=1)  # >= the layout's reach of a box, cylinder or sphere
        eye, axes = bases[:, 0], bases[:, 1:].transpose(0, 2, 1)
        keep = self._in_view(parts.position[None] @ axes - eye[:, None, :] @ axes, reach).any(0)
        if keep.all():
            return parts, (parts.layout, None)
        sub = SceneParts(parts.layout, parts.body[keep], parts.kind[keep], parts.rotation[keep], parts.position[keep],
                         parts.dims[keep], parts.rgba[keep])
        return sub, (parts.layout, keep.tobytes())

    # -- bodies ---------------------------------------------------------------------------------------
    def _project(self, cam: np.ndarray) -> np.ndarray:
        """Camera coordinates (right, up, depth > 0) -> image (col, row), in pixels."""
        return cam[..., :2] / cam[..., 2:3] * self._pix_scale + self._pix_offset

    def _clip_near(self, poly: np.ndarray) -> np.ndarray:
        """Sutherland-Hodgman against the near plane (depth > near) in camera coordinates."""
        near = self.config.near
        out = []
        for i in range(len(poly)):
            a, b = poly[i], poly[(i + 1) % len(poly)]
            ina, inb = a[2] > near, b[2] > near
            if ina:
                out.append(a)
            if ina != inb:
                out.append(a + (b - a) * (near - a[2]) / (b[2] - a[2]))
        return np.array(out)

    def _draw_bodies(self, images: np.ndarray, scene: _Scene, bases: np.ndarray, own) -> None:
        """Every camera's view of the bodies, far to near (painter's algorithm), flat-shaded faces."""
        c, lay = self.config, scene.layout
        eye, axes = bases[:, 0], bases[:, 1:].transpose(0, 2, 1)  # world offset @ axes -> (right, up, depth)
        cam = scene.points[None] @ axes - (eye[:, None, :] @ axes)  # (k, points, 3)
        n, nb = lay.n_points, lay.n_boxes
        z = cam[:, n:, 2]  # the parts' centres' depth
        seen = self._in_view(cam[:, n:], lay.reach)
        if own is not None:
            seen &= lay.body[None, :] != np.asarray(own)[:, None]
        if not seen.any():
            return
        cam = cam[:, :n]
        front = cam[..., 2] > c.near
        safe = cam.copy()
        safe[..., 2] = np.maximum(safe[..., 2], c.near)  # points behind the lens are only used clipped
        pix = self._project(safe)
        # every (camera, part) seen, far to near within each camera (ties in the parts' order)
        ks, items = np.nonzero(seen)
        order = np.lexsort((-z[ks, items], ks))
        ks, items = ks[order], items[order]
        rank = np.arange(len(ks))
        # the polygons in blocks of one length: sort keys (8 per part: a box's faces in order),
        # points (m, V, 2), colours (m, 3), cameras (m,)
        keys, blocks, colours, cams = [], [], [], []

        def add(key, points, colour, k):
            keys.append(key), blocks.append(points), colours.append(colour), cams.append(k)

        is_box = items < nb
        if is_box.any():
            bk, bi, br = ks[is_box], items[is_box], rank[is_box]
            whole = front[bk[:, None], 8 * bi[:, None] + np.arange(8)].all(1)  # every corner before the lens
            # backface culling, as TinyRenderer: a face is drawn when the eye is on its outer side
            facing = (np.einsum("bfj,bfj->bf", scene.face_anchor[bi], scene.normals[bi])
                      < np.einsum("pj,pfj->pf", eye[bk], scene.normals[bi]))  # (pairs, 6)
            p, f = np.nonzero(facing & whole[:, None])
            add(br[p] * 8 + f, pix[bk[p, None], 8 * bi[p, None] + _BOX_FACES[f]], scene.colours[bi[p], f], bk[p])
            for q in np.flatnonzero(~whole).tolist():  # a box across the near plane: its faces clipped
                box = cam[bk[q], 8 * bi[q] + np.arange(8)]
                for f in np.flatnonzero(facing[q]).tolist():
                    clipped = self._clip_near(box[_BOX_FACES[f]])
                    if len(clipped) >= 3:
                        add([br[q] * 8 + f], self._project(clipped)[None], scene.colours[bi[q], f][None], [bk[q]])
        for q in np.flatnonzero(~is_box).tolist():
            k, hull = int(ks[q]), int(items[q]) - nb
            a, b = lay.hull_slices[hull]
            if front[k, a:b].all():  # else a wheel or caster against the lens, hidden by its chassis
                points = cv2.convexHull(pix[k, a:b].astype(np.float32))[:, 0].astype(np.float64)
                add([rank[q] * 8], points[None], lay.hull_colour[hull][None], [k])
        if not sum(len(b) for b in blocks):
            return
        pts, lens = _padded(blocks)
        order = np.argsort(np.concatenate(keys), kind="stable")
        _paint(images, pts[order], lens[order], np.concatenate(colours)[order], np.concatenate(cams).astype(np.intp)[order])
