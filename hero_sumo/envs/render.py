"""Bird's-eye frames of an episode, episode videos, and the window of ``render_mode="human"``.

The road picture is the same one the robots' cameras see as ground texture (sim/road_image.py);
robots are coloured by their running option, SUMO's vehicles by their SUMO colour. The renderer
takes the env it draws and imports none (``python -m hero_sumo.render`` is the command).
"""

from __future__ import annotations

import math
import os
import sys
import warnings
from pathlib import Path

import cv2
import numpy as np

from hero_sumo.task.options import OPTION_NAMES

OPTION_COLORS = {  # RGB
    -1: (200, 200, 200),
    0: (40, 140, 255),  # keep lane
    1: (255, 200, 0),  # slow down
    2: (60, 200, 90),  # accelerate
    3: (230, 60, 200),  # lane change
}


SUMO_CAR = (150, 110, 80)  # SUMO's cars whose own colour would read as an option's (its default yellow)


def _near_an_option_colour(rgb) -> bool:
    return any(sum(abs(int(c) - o) for c, o in zip(rgb, col, strict=True)) < 120 for col in OPTION_COLORS.values())


class BirdsEye:
    """Renders the env's current instant as an RGB array (H, W, 3) uint8: a window that follows the
    robots, or with ``whole=True`` the whole network (scenario previews)."""

    def __init__(self, env, window_m: float = 4.0, whole: bool = False):
        self.env = env
        self.whole = whole
        self.road = env.cosim.world.road
        self.width = env.cfg.render_width
        x0, y0, x1, y1 = env.geometry.bounds
        if whole:
            window_m = max(x1 - x0, (y1 - y0) * 4 / 3) + 0.6
            self.height_m = max(y1 - y0 + 0.6, 1.2)
        else:
            self.height_m = min(max(y1 - y0 + 0.6, 1.2), window_m * 0.75)
        self.window_m = window_m
        self.height = int(round(self.width * self.height_m / window_m)) // 2 * 2
        self.ppm_out = self.width / window_m

    def _view_centre(self) -> tuple[float, float]:
        x0, y0, x1, y1 = self.env.geometry.bounds
        if self.whole:
            return (x0 + x1) / 2, (y0 + y1) / 2
        pts = np.array([(s.x, s.y) for s in self.env.cosim.learners.values()])
        cx = float(np.clip(pts[:, 0].mean() + 0.5, x0 + self.window_m / 2 - 1, x1 - self.window_m / 2 + 1))
        cy = float(pts[:, 1].mean()) if (y1 - y0) > self.height_m else (y0 + y1) / 2
        return cx, cy

    def _background(self, cx: float, cy: float) -> np.ndarray:
        r = self.road
        scale = r.ppm / self.ppm_out
        # affine map from output pixels to road-image pixels
        u0 = (cx - self.window_m / 2 - r.x_min) * r.ppm
        v0 = (r.y_max - (cy + self.height_m / 2)) * r.ppm
        m = np.array([[scale, 0, u0], [0, scale, v0]], np.float32)
        return cv2.warpAffine(r.image, m, (self.width, self.height), flags=cv2.INTER_AREA | cv2.WARP_INVERSE_MAP,
                              borderMode=cv2.BORDER_CONSTANT, borderValue=(96, 128, 84))

    def frame(self) -> np.ndarray:
        env = self.env
        cs = env.cosim
        cx, cy = self._view_centre()
        img = self._background(cx, cy)
        k = self.ppm_out

        def px(x, y):
            return (x - (cx - self.window_m / 2)) * k, ((cy + self.height_m / 2) - y) * k

        def box(x, y, yaw, length, width, color, outline=(20, 20, 20)):
            c, s = math.cos(yaw), math.sin(yaw)
            corners = [(x + c * dx - s * dy, y + s * dx + c * dy) for dx, dy in
                       ((length / 2, width / 2), (length / 2, -width / 2), (-length / 2, -width / 2), (-length / 2, width / 2))]
            pts = np.round(np.array([px(*p) for p in corners]) * 16).astype(np.int32)
            cv2.fillPoly(img, [pts], color, cv2.LINE_AA, shift=4)
            cv2.polylines(img, [pts], True, outline, 1, cv2.LINE_AA, shift=4)
            nose = np.round(np.array([px(*corners[0]), px(*corners[1])]) * 16).astype(np.int32)
            cv2.polylines(img, [nose], False, (255, 255, 255), 2, cv2.LINE_AA, shift=4)

        tags = []  # drawn last, on a dark plate, so that neither the lidar nor a neighbour hides them

        def tag(x, y, text, colour, above: float):
            u, v = px(x, y)
            tags.append((text, (int(u) - 12, int(v) - int(above * k / 2) - 6), colour))

        for vid, veh in cs.traffic.items():
            colour = tuple(int(255 * c) for c in veh.color)
            box(veh.x, veh.y, veh.yaw, veh.length, veh.width, SUMO_CAR if _near_an_option_colour(colour) else colour,
                (235, 235, 235))
            if vid in env.scenario.blocker_ids:
                tag(veh.x, veh.y, "blocker", (255, 255, 255), veh.width)
        if env.cfg.render_lidar:
            for a, rays in cs.scan(list(cs.learners)).items():
                me = cs.learners[a]
                ang = me.yaw + 2 * np.pi * np.arange(len(rays)) / len(rays)
                d = rays * env.cfg.lidar_range
                hit = rays < 0.999
                for th, dist in zip(ang[hit][::3], d[hit][::3], strict=True):
                    p0, p1 = px(me.x, me.y), px(me.x + dist * math.cos(th), me.y + dist * math.sin(th))
                    cv2.line(img, tuple(int(v) for v in p0), tuple(int(v) for v in p1), (255, 80, 80), 1, cv2.LINE_AA)
        for a, me in cs.learners.items():
            o = env.option_states.get(a)
            option = int(o.option) if o is not None else -1
            spec = cs.specs[a]
            outline = (255, 0, 0) if me.collision else (255, 140, 0) if me.off_road else (20, 20, 20)
            box(me.x, me.y, me.yaw, spec.length, spec.width, OPTION_COLORS[option], outline)
            label = a.replace("learner_", "L") + (" CRASH" if me.collision else " OFF ROAD" if me.off_road else "")
            tag(me.x, me.y, label, (255, 60, 60) if me.collision else (255, 160, 0) if me.off_road else (255, 255, 255),
                spec.width)
        for text, (u, v), colour in tags:
            (w, h), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, 0.45, 1)
            cv2.rectangle(img, (u - 2, v - h - 2), (u + w + 2, v + base), (25, 25, 25), -1)
            cv2.putText(img, text, (u, v), cv2.FONT_HERSHEY_SIMPLEX, 0.45, colour, 1, cv2.LINE_AA)
        panels = [self._header()]
        if env.cfg.render_cameras:
            panels.append(self._insets())
        return np.concatenate([*panels, img], axis=0)

    def _header(self) -> np.ndarray:
        env = self.env
        img = np.zeros((24, self.width, 3), np.uint8)
        parts = [f"t={env.cosim.time:5.1f}s"]
        for a in env.possible_agents:
            o = env.option_states.get(a)
            tag = " (merger)" if a == env.merger else ""
            parts.append(f"{a.replace('learner_', 'L')}{tag}: {OPTION_NAMES[int(o.option)] if o is not None else '-'}")
        cv2.putText(img, "   ".join(parts), (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1, cv2.LINE_AA)
        x = img.shape[1] - 6
        legend = [*zip(OPTION_NAMES, [OPTION_COLORS[i] for i in range(4)], strict=True), ("SUMO car", SUMO_CAR)]
        for name, color in reversed(legend):
            (w, _), _ = cv2.getTextSize(name, cv2.FONT_HERSHEY_SIMPLEX, 0.4, 1)
            x -= w + 18
            cv2.rectangle(img, (x, 7), (x + 10, 17), color, -1)
            cv2.putText(img, name, (x + 13, 17), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1, cv2.LINE_AA)
        return img

    def _insets(self) -> np.ndarray:
        """One strip with every robot's camera image, as the robot sees it."""
        env = self.env
        ids = list(env.cosim.learners)
        images = env.cosim.images(ids)
        size = 96
        strip = np.full((size + 8, self.width, 3), 30, np.uint8)
        for i, a in enumerate(ids):
            x0 = 6 + i * (size + 8)
            if x0 + size > self.width:
                break
            strip[4:4 + size, x0:x0 + size] = cv2.resize(images[a], (size, size), interpolation=cv2.INTER_NEAREST)
            cv2.putText(strip, a.replace("learner_", "L"), (x0 + 3, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 0), 1, cv2.LINE_AA)
        return strip


VIDEO_SUFFIXES = (".mp4", ".gif")


def check_video_path(out: str | Path) -> Path:
    """The video's path, refused before anything runs when its suffix is not one we write."""
    out = Path(out)
    if out.suffix.lower() not in VIDEO_SUFFIXES:
        raise ValueError(f"{out}: a video must end in .mp4 or .gif (got {out.suffix or 'no suffix'!r})")
    return out


def write_video(frames: list[np.ndarray], out: str | Path, fps: int) -> Path:
    """Write frames to .mp4 (H.264 via imageio-ffmpeg) or .gif; a temp file is renamed into place."""
    import imageio.v2 as imageio

    out = check_video_path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.stem}.tmp{out.suffix}")
    if out.suffix.lower() == ".gif":
        imageio.mimsave(tmp, frames, duration=1000 / fps, loop=0)
    elif out.suffix.lower() == ".mp4":
        with imageio.get_writer(tmp, fps=fps, codec="libx264", quality=7, macro_block_size=2, ffmpeg_log_level="error") as w:
            for f in frames:
                w.append_data(f)
    else:
        raise ValueError(f"{out}: video must end in .mp4 or .gif")
    tmp.replace(out)
    return out


def record_episode(env, policy, seed: int, every: int = 1) -> tuple[list[np.ndarray], dict]:
    """Run one option-level episode under ``policy(env) -> {agent: option}``, a frame per control step."""
    frames: list[np.ndarray] = []
    count = [0]

    def grab(e):
        count[0] += 1
        if count[0] % every == 0:
            frames.append(e.render())

    env.reset(seed=seed)
    frames.append(env.render())
    env.unwrapped.frame_callback = grab
    infos = {}
    try:
        while env.agents:
            _, _, _, _, infos = env.step(policy(env))
    finally:
        env.unwrapped.frame_callback = None
    return frames, next(iter(infos.values()))["episode"]


_NON_GUI = ("agg", "pdf", "ps", "svg", "pgf", "cairo", "template", "module://matplotlib_inline.backend_inline")


class Window:
    """The frames of ``render_mode="human"`` in a matplotlib window. Where no display or GUI backend
    exists (a server, CI), one warning and nothing is shown: the episode runs as with no rendering."""

    def __init__(self, title: str, fps: float = 5.0):
        self.fps, self._fig, self._image = fps, None, None
        import matplotlib

        display = sys.platform in ("darwin", "win32") or bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
        backend = matplotlib.get_backend().lower() if display else "agg"
        if not display or backend in _NON_GUI:
            warnings.warn("render_mode='human': no display or GUI backend here, frames are not shown "
                          "(use render_mode='rgb_array' to get them as arrays)", RuntimeWarning, stacklevel=4)
            return
        import matplotlib.pyplot as plt

        self._plt = plt
        self._fig = plt.figure(title)

    def show(self, frame: np.ndarray) -> None:
        if self._fig is None:
            return
        if self._image is None:
            ax = self._fig.add_axes((0, 0, 1, 1))
            ax.set_axis_off()
            self._image = ax.imshow(frame)
        else:
            self._image.set_data(frame)
        self._plt.pause(1.0 / self.fps)

    def close(self) -> None:
        if self._fig is not None:
            self._plt.close(self._fig)
            self._fig = None
