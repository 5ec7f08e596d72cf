"""An independent renderer of follower's-eye dance videos, for evaluating the
recogniser on footage made with as few of its assumptions as possible.

It shares no code and few choices with the simulator's renderer (sim::dance):

- the scene is composited from textured planes warped by homographies
  (cv2.warpPerspective), not ray cast: a far wall or a tree line, a floor or the
  ground, the sky at infinity, poles in between;
- the lens is the real AR.Drone 2.0 front camera's plumb-bob calibration
  (ardrone_autonomy's ardrone_front.yaml: fx 569.9, fy 568.0, cx 331.4, cy 135.9,
  k1 -0.5266, k2 0.2744, p1 0.0211, p2 -0.0064), applied with cv2.remap, not the
  ATAN model;
- the drone is drawn as a 3-D wire-and-disc model projected point by point with
  anti-aliased primitives and motion blur (sub-frame samples), in other colours;
- the flight follows its waypoints through a second-order position controller
  with a speed limit (overshoot, rounded and cut corners, slowing at vertices),
  not a constant-speed polyline;
- the follower's sway is a damped second-order random process per axis, with
  occasional gusts, not a sum of sinusoids; its position drifts as a random walk;
- sensor noise is Gaussian per channel after a slight optical blur and a
  vignette; exposure drifts and flickers;
- frames go to the ffmpeg command line (libx264 at a bitrate, or mpeg4 at a
  fixed quantiser), at 25 or 30 fps.

With `--waggles N` it also renders N waggle dances (mission::waggle's
protocol as docs/mission.md states it: six runs of 1.2 m swinging ±0.1 m
sideways at about 0.8 Hz, a whole number of swings a run, lasting
1.5 s + 0.4 s per metre of distance, each followed by a 4 s return loop 0.8 m
out, to the right and the left by turns; the run's angle clockwise from up is
the bearing). Their flight is this renderer's own: a controller that tracks the
set-point with feed-forward through an attitude lag and a tilt limit (so the
swing falls short and lags), pushed about by a random wind, seen within 10° of
face-on, as a forager faces its follower.

It writes DIR/*.mp4, per video a *.truth.json (the dancer's centre in the
first frame's picture, null while it is not dancing) and DIR/manifest.json in
the format `mrocs eval --videos DIR` reads.

    python field_render.py DIR [--per-class 12] [--waggles 0] [--seed 1] [--size 640x360]
"""
import argparse
import json
import math
import multiprocessing
import os
import subprocess
import sys

import cv2
import numpy as np

FX, FY, CX, CY = 569.88, 568.01, 331.40, 135.88
DIST = np.array([-0.5266, 0.2744, 0.02114, -0.00639, 0.0])
KINDS_NONE = ["hover", "line", "arc", "wander", "figure-eight", "cross"]


# ---------------------------------------------------------------------------
# camera


def rot(yaw, pitch, roll):
    """World-to-camera rotation. World: x right, y forward, z up. Camera: x right,
    y down, z forward. yaw turns right, pitch up, roll clockwise."""
    base = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])  # world -> camera axes
    cy, sy = math.cos(yaw), math.sin(yaw)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cr, sr = math.cos(roll), math.sin(roll)
    # Rotations of the camera in its own frame.
    ry = np.array([[cy, 0, -sy], [0, 1, 0], [sy, 0, cy]])
    rx = np.array([[1, 0, 0], [0, cp, sp], [0, -sp, cp]])
    rz = np.array([[cr, sr, 0], [-sr, cr, 0], [0, 0, 1]])
    return rz @ rx @ ry @ base


class Camera:
    def __init__(self, w, h):
        s = w / 640.0
        self.w, self.h = w, h
        self.k = np.array([[FX * s, 0, CX * s], [0, FY * s, CY * s], [0, 0, 1.0]])
        # The undistorted view is rendered larger, so the barrel-distorted frame
        # can be sampled from it everywhere: as large as the lens needs.
        xs, ys = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
        pts = np.stack([xs.ravel(), ys.ravel()], axis=1).reshape(-1, 1, 2)
        und = cv2.undistortPoints(pts, self.k, DIST).reshape(-1, 2)
        ux = und[:, 0] * self.k[0, 0] + self.k[0, 2]
        uy = und[:, 1] * self.k[1, 1] + self.k[1, 2]
        self.off = (int(-ux.min()) + 4, int(-uy.min()) + 4)
        self.kp = self.k.copy()
        self.kp[0, 2] += self.off[0]
        self.kp[1, 2] += self.off[1]
        self.uw = int(ux.max()) + self.off[0] + 4
        self.uh = int(uy.max()) + self.off[1] + 4
        self.map_x = (ux + self.off[0]).reshape(h, w).astype(np.float32)
        self.map_y = (uy + self.off[1]).reshape(h, w).astype(np.float32)

    def distort(self, undistorted):
        return cv2.remap(undistorted, self.map_x, self.map_y, cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_REPLICATE)

    def project(self, r, t, points):
        """World points (N×3) -> distorted pixels (N×2), and depth."""
        cam = (r @ (points - t).T).T
        z = cam[:, 2]
        ok = z > 0.05
        rvec, _ = cv2.Rodrigues(np.eye(3))
        px, _ = cv2.projectPoints(cam[ok].reshape(-1, 1, 3), rvec, np.zeros(3), self.k, DIST)
        out = np.full((len(points), 2), np.nan)
        out[ok] = px.reshape(-1, 2)
        return out, z

    def project_ideal(self, r, t, points):
        """World points -> pixels of the padded undistorted view."""
        cam = (r @ (points - t).T).T
        z = np.maximum(cam[:, 2], 1e-3)
        u = self.kp[0, 0] * cam[:, 0] / z + self.kp[0, 2]
        v = self.kp[1, 1] * cam[:, 1] / z + self.kp[1, 2]
        return np.stack([u, v], axis=1), cam[:, 2]


# ---------------------------------------------------------------------------
# textures


def fractal(rng, size, octaves=5):
    out = np.zeros((size, size), np.float32)
    amp, total = 1.0, 0.0
    for o in range(octaves):
        n = 2 ** (o + 2)
        grid = rng.random((n, n)).astype(np.float32)
        out += amp * cv2.resize(grid, (size, size), interpolation=cv2.INTER_CUBIC)
        total += amp
        amp *= 0.55
    out /= total
    return (out - out.min()) / max(1e-6, out.max() - out.min())


def wall_texture(rng, indoor):
    size = 1024
    n = fractal(rng, size)
    if indoor:
        base = np.array([170, 176, 182], np.float32) * (0.85 + 0.3 * rng.random())
        img = base[None, None, :] * (0.82 + 0.3 * n[..., None])
        # Windows, doors, shelves and notice boards.
        for _ in range(rng.integers(5, 10)):
            x0, y0 = rng.integers(0, size - 200), rng.integers(100, size - 300)
            w, h = rng.integers(60, 220), rng.integers(80, 280)
            colour = rng.choice([[235, 240, 245], [60, 70, 90], [120, 80, 50], [40, 110, 60], [200, 60, 50]])
            cv2.rectangle(img, (int(x0), int(y0)), (int(x0 + w), int(y0 + h)),
                          [float(c) for c in colour], -1, cv2.LINE_AA)
            cv2.rectangle(img, (int(x0), int(y0)), (int(x0 + w), int(y0 + h)), (30, 30, 30), 3, cv2.LINE_AA)
        cv2.line(img, (0, size - 120), (size, size - 120), (90, 90, 95), 10, cv2.LINE_AA)
    else:
        # A tree line: dark irregular canopy over a lighter trunk zone.
        img = np.zeros((size, size, 3), np.float32)
        # Tree tops 8 to 14 m up on a 120 m tall plane.
        top = (0.88 + 0.05 * fractal(rng, size, 4)[0]) * size
        for x in range(size):
            t = int(top[x])
            img[t:, x] = [40, 85, 45]
        img *= (0.6 + 0.7 * n[..., None])
    return np.clip(img, 0, 255).astype(np.uint8)


def floor_texture(rng, indoor):
    size = 1024
    n = fractal(rng, size)
    if indoor:
        img = np.array([110, 120, 135], np.float32)[None, None, :] * (0.7 + 0.5 * n[..., None])
        for k in range(0, size, 64):
            cv2.line(img, (k, 0), (k, size), (80, 85, 90), 2, cv2.LINE_AA)
            cv2.line(img, (0, k), (size, k), (80, 85, 90), 2, cv2.LINE_AA)
    else:
        img = np.array([70, 140, 90], np.float32)[None, None, :] * (0.55 + 0.7 * n[..., None])
    return np.clip(img, 0, 255).astype(np.uint8)


def sky_texture(rng, w, h):
    n = fractal(rng, 1024, 6)
    sky = np.zeros((1024, 1024, 3), np.float32)
    grad = np.linspace(0.75, 1.0, 1024)[:, None]
    sky[..., 0] = 235 * grad
    sky[..., 1] = 190 * grad
    sky[..., 2] = 140 * grad
    cloud = np.clip((n - 0.5) * 2.5, 0, 1)[..., None]
    sky = sky * (1 - cloud) + 245 * cloud
    return np.clip(sky, 0, 255).astype(np.uint8)


# ---------------------------------------------------------------------------
# scene planes


def plane_homography(cam, r, t, origin, ex, ey, tex_size, extent_x, extent_y):
    """Texture pixel (u, v) -> undistorted padded image: the plane point is
    origin + u/tex * extent_x * ex + v/tex * extent_y * ey."""
    corners = []
    for u, v in [(0, 0), (1, 0), (1, 1), (0, 1)]:
        corners.append(origin + u * extent_x * ex + v * extent_y * ey)
    px, z = cam.project_ideal(r, t, np.array(corners))
    if np.any(z <= 0.1):
        return None
    src = np.array([[0, 0], [tex_size, 0], [tex_size, tex_size], [0, tex_size]], np.float32)
    return cv2.getPerspectiveTransform(src, px.astype(np.float32))


class Scene:
    def __init__(self, rng, indoor, cam):
        self.indoor = indoor
        self.floor = floor_texture(rng, indoor)
        self.wall_dist = rng.uniform(10, 16) if indoor else rng.uniform(35, 60)
        if indoor:
            self.far = wall_texture(rng, True)
        else:
            # Trees against the sky, one far plane: at 35 m and beyond a follower's
            # centimetres of drift show no parallax between them.
            trees = wall_texture(rng, False)
            sky = sky_texture(rng, cam.uw, cam.uh)
            self.far = np.where(trees.max(axis=2, keepdims=True) > 0, trees, sky)
        self.poles = []

    def render(self, cam, r, t):
        w, h = cam.uw, cam.uh
        img = np.full((h, w, 3), 200, np.uint8)
        d = self.wall_dist
        # Back to front, each plane straight into the frame (pixels outside its
        # texture are left alone).
        height = 6.0 if self.indoor else 120.0
        width = 60.0 if self.indoor else 400.0
        planes = [(self.far, np.array([-width / 2, d, height]), np.array([1.0, 0, 0]),
                   np.array([0, 0, -1.0]), width, height)]
        # The floor from the far plane to 2.5 m ahead (nearer is below the view),
        # 40 m wide: its corners stay in front of the camera however it turns.
        planes.append((self.floor, np.array([-20.0, d, 0.0]), np.array([1.0, 0, 0]),
                       np.array([0, -1.0, 0]), 40.0, d - 2.5))
        for tex, origin, ex, ey, sx, sy in planes:
            hp = plane_homography(cam, r, t, origin, ex, ey, tex.shape[0], sx, sy)
            if hp is not None:
                cv2.warpPerspective(tex, hp, (w, h), dst=img, flags=cv2.INTER_LINEAR,
                                    borderMode=cv2.BORDER_TRANSPARENT)
        for pole in self.poles:
            self.draw_pole(img, cam, r, t, pole)
        return img

    def draw_pole(self, img, cam, r, t, pole):
        x, y, radius, colour = pole
        # A vertical cylinder drawn as its silhouette, shaded across.
        pts = np.array([[x - radius, y, 0.0], [x + radius, y, 0.0],
                        [x + radius, y, 4.0], [x - radius, y, 4.0]])
        px, z = cam.project_ideal(r, t, pts)
        if np.any(z <= 0.1):
            return
        x0 = int(max(0, px[:, 0].min() - 2))
        x1 = int(min(img.shape[1], px[:, 0].max() + 3))
        y0 = int(max(0, px[:, 1].min() - 2))
        y1 = int(min(img.shape[0], px[:, 1].max() + 3))
        if x1 <= x0 or y1 <= y0:
            return
        patch = img[y0:y1, x0:x1]
        mask = np.zeros(patch.shape[:2], np.uint8)
        poly = px - np.array([x0, y0])
        cv2.fillConvexPoly(mask, np.round(poly * 16).astype(np.int32), 255, cv2.LINE_AA, shift=4)
        left, right = poly[:, 0].min(), poly[:, 0].max()
        xs = np.arange(patch.shape[1], dtype=np.float32)
        shade = np.clip((xs - left) / max(1.0, right - left), 0, 1)
        shade = 0.6 + 0.4 * np.sin(shade * math.pi)
        layer = np.array(colour, np.float32)[None, None, :] * shade[None, :, None]
        a = (mask.astype(np.float32) / 255.0)[..., None]
        img[y0:y1, x0:x1] = (patch * (1 - a) + layer * a).astype(np.uint8)


# ---------------------------------------------------------------------------
# the drone


def drone_points(center, heading, tilt):
    """Sample points of an AR.Drone-like airframe: four rotor discs on a cross,
    a body. Returns (points, colours, radii in metres)."""
    pts, cols, rad = [], [], []
    ch, sh = math.cos(heading), math.sin(heading)

    def body_to_world(b):
        x, y, z = b
        # Tilt (pitch forward) then heading.
        y2 = y * math.cos(tilt) - z * math.sin(tilt)
        z2 = y * math.sin(tilt) + z * math.cos(tilt)
        return center + np.array([x * ch - y2 * sh, x * sh + y2 * ch, z2])

    arm = 0.17
    for sx, sy in [(1, 1), (1, -1), (-1, 1), (-1, -1)]:
        c = np.array([sx * arm, sy * arm, 0.0])
        for k in range(16):
            a = k / 16 * 2 * math.pi
            pts.append(body_to_world(c + np.array([0.1 * math.cos(a), 0.1 * math.sin(a), 0.0])))
            cols.append((70, 70, 78))
            rad.append(0.025)
        pts.append(body_to_world(c))
        cols.append((30, 30, 35))
        rad.append(0.05)
    for k in range(-4, 5):
        for a in (1, -1):
            pts.append(body_to_world(np.array([k * 0.04 * a, k * 0.04, 0.0])))
            cols.append((35, 35, 40))
            rad.append(0.02)
    for k in range(-3, 4):
        pts.append(body_to_world(np.array([0.0, k * 0.03, 0.01])))
        cols.append((40, 90, 200))  # a blue shell
        rad.append(0.045)
    return np.array(pts), cols, rad


def draw_drone(img, cam, r, t, center, heading, tilt, subframes):
    """Motion blur: the average of sub-frame renders, done in the drone's
    bounding box only."""
    projected = []
    for c in subframes:
        pts, cols, rad = drone_points(c, heading, tilt)
        px, z = cam.project_ideal(r, t, pts)
        if np.any(z <= 0.1):
            return
        radii = np.maximum(0.8, cam.kp[0, 0] * np.array(rad) / z)
        projected.append((px, z, cols, radii))
    allpx = np.concatenate([p[0] for p in projected])
    margin = 4 + max(p[3].max() for p in projected)
    x0 = int(max(0, allpx[:, 0].min() - margin))
    y0 = int(max(0, allpx[:, 1].min() - margin))
    x1 = int(min(img.shape[1], allpx[:, 0].max() + margin))
    y1 = int(min(img.shape[0], allpx[:, 1].max() + margin))
    if x1 <= x0 or y1 <= y0:
        return
    patch = img[y0:y1, x0:x1]
    acc = np.zeros(patch.shape, np.float32)
    for px, z, cols, radii in projected:
        layer = patch.copy()
        for i in np.argsort(-z):
            cv2.circle(layer, (int((px[i, 0] - x0) * 16), int((px[i, 1] - y0) * 16)),
                       int(radii[i] * 16), cols[i], -1, cv2.LINE_AA, shift=4)
        acc += layer
    img[y0:y1, x0:x1] = (acc / len(projected)).astype(np.uint8)


# ---------------------------------------------------------------------------
# motion


def shape_waypoints(kind, size, rng):
    r = size / 2
    if kind == "triangle":
        return [(r * math.cos(math.pi / 2 + k * 2 * math.pi / 3), r * math.sin(math.pi / 2 + k * 2 * math.pi / 3)) for k in range(3)], True
    if kind == "rectangle":
        aspect = rng.uniform(1.0, 1.6)
        a, b = r * math.sqrt(aspect), r / math.sqrt(aspect)
        return [(-a, -b), (a, -b), (a, b), (-a, b)], True
    if kind == "circle":
        return None, True
    return None, False


def fly(kind, size, fps, rng, reach):
    """The dancer's positions in its plane (metres, u right, v up), per frame,
    from a second-order controller chasing waypoints (or a moving setpoint)."""
    dt = 1.0 / fps
    vmax = rng.uniform(0.6, 1.3)
    kp, kd = rng.uniform(1.5, 3.0), rng.uniform(1.8, 2.8)
    pos = np.zeros(2)
    vel = np.zeros(2)
    out = []
    r = size / 2

    def chase(target, steps):
        nonlocal pos, vel
        for _ in range(steps):
            acc = kp * (np.array(target) - pos) - kd * vel
            vel = vel + acc * dt
            speed = np.linalg.norm(vel)
            if speed > vmax:
                vel *= vmax / speed
            pos = pos + vel * dt
            out.append(pos.copy())

    way, closed = shape_waypoints(kind, size, rng)
    if way is not None:
        pos = np.array(way[0], float)
        for p in way[1:] + [way[0]]:
            d = np.linalg.norm(np.array(p) - pos)
            chase(p, int((d / vmax + rng.uniform(0.6, 1.4)) * fps))
    elif kind == "circle":
        rx, ry = r, r * rng.uniform(0.9, 1.1)
        period = 2 * math.pi * r / vmax
        n = int(period * fps)
        pos = np.array([rx, 0.0])
        for i in range(n):
            a = i / n * 2 * math.pi
            chase((rx * math.cos(a), ry * math.sin(a)), 1)
        # The setpoint runs at the speed limit, so the drone lags it: it flies on
        # to the start (a dancer completes its loop), then holds there briefly.
        for _ in range(3 * fps):
            if np.linalg.norm(pos - (rx, 0.0)) < 0.02 * r:
                break
            chase((rx, 0.0), 1)
        chase((rx, 0.0), int(rng.uniform(0.3, 0.8) * fps))
    elif kind == "hover":
        chase((0.0, 0.0), int(rng.uniform(5, 8) * fps))
    elif kind == "line":
        for p in [(-r, 0), (r, 0), (-r, 0), (r, 0)]:
            chase(p, int((2 * r / vmax + 1.0) * fps))
    elif kind == "arc":
        span = rng.uniform(0.8, 1.3) * math.pi
        n = int(span * r / vmax * fps)
        pos = np.array([r, 0.0])
        for i in range(n):
            a = i / n * span
            chase((r * math.cos(a), r * math.sin(a)), 1)
    elif kind == "wander":
        target = np.zeros(2)
        for _ in range(int(rng.uniform(7, 10) * fps)):
            target = np.clip(target + rng.normal(0, 0.04, 2), -r, r)
            chase(tuple(target), 1)
    elif kind == "figure-eight":
        n = int(2.6 * math.pi * r / vmax * fps)
        pos = np.array([0.0, 0.0])
        for i in range(n):
            a = i / n * 2 * math.pi
            chase((r * math.sin(a), r * math.sin(a) * math.cos(a)), 1)
    elif kind == "cross":
        pos = np.array([-reach, 0.0])
        chase((reach, rng.uniform(-0.3, 0.3) * reach), int(2 * reach / vmax * fps) + 10)
    return np.array(out)


# The waggle dance's protocol (docs/mission.md, "The waggle dance").
RUNS, RUN_LENGTH, SWING, WAGGLE_HZ = 6, 1.2, 0.2, 0.8
LOOP_SECONDS, LOOP_WIDTH = 4.0, 0.8
SECONDS_AT_ZERO, SECONDS_PER_METRE = 1.5, 0.4


def waggle_setpoint(bearing_deg, distance_m, t):
    """Where the protocol puts the dancer t seconds in (metres in its plane, u
    right, v up, from the run's middle); None once the dance is over."""
    run = SECONDS_AT_ZERO + SECONDS_PER_METRE * distance_m
    period = run + LOOP_SECONDS
    k = int(t // period)
    if k >= RUNS:
        return None
    tau = t - k * period
    b = math.radians(bearing_deg)
    axis = np.array([math.sin(b), math.cos(b)])
    right = np.array([math.cos(b), -math.sin(b)])
    if tau < run:
        swings = max(1, round(WAGGLE_HZ * run))
        # Out and back, starting and ending at rest on the run's line.
        sideways = SWING * math.sin(math.pi * swings * tau / run) ** 2
        return axis * RUN_LENGTH * (tau / run - 0.5) + np.array([sideways, 0.0])
    # The return loop: half an ellipse from the run's end back to its start,
    # out to one side, eased in and out.
    x = (tau - run) / LOOP_SECONDS
    a = math.pi * (x - math.sin(2 * math.pi * x) / (2 * math.pi))
    side = 1.0 if k % 2 == 0 else -1.0
    return axis * RUN_LENGTH / 2 * math.cos(a) + right * side * LOOP_WIDTH * math.sin(a)


def fly_waggle(bearing_deg, distance_m, fps, rng):
    """The waggle dance as a drone flies it: the set-point's acceleration fed
    forward with position and velocity feedback, through a first-order attitude
    lag and a tilt limit, with a gusting wind pushing."""
    dt = 1.0 / fps
    sub = 10
    h = dt / sub
    kp, kd = rng.uniform(2.0, 4.0), rng.uniform(2.0, 3.5)
    lag = rng.uniform(0.08, 0.2)
    a_max = 9.81 * math.tan(math.radians(rng.uniform(10.0, 14.0)))
    gust = rng.uniform(0.05, 0.3)
    ref = lambda t: waggle_setpoint(bearing_deg, distance_m, t)
    pos = ref(0.0).copy()
    vel = np.zeros(2)
    acc = np.zeros(2)
    wind = np.zeros(2)
    out = []
    t = 0.0
    while True:
        p0, p1, p2 = ref(t), ref(t + h), ref(t + 2 * h)
        if p2 is None:
            break
        for _ in range(sub):
            p0, p1, p2 = ref(t), ref(t + h), ref(t + 2 * h)
            if p2 is None:
                break
            v_ref = (p1 - p0) / h
            a_ref = (p2 - 2 * p1 + p0) / (h * h)
            command = a_ref + kp * (p0 - pos) + kd * (v_ref - vel)
            norm = np.linalg.norm(command)
            if norm > a_max:
                command *= a_max / norm
            acc = acc + (command - acc) * h / lag
            wind = wind + (-wind / 2.0) * h + rng.normal(0, gust * math.sqrt(h), 2)
            vel = vel + (acc + wind) * h
            pos = pos + vel * h
            t += h
        out.append(pos.copy())
    return np.array(out)


class Sway:
    """Per axis a damped oscillator driven by noise, plus rare gusts."""

    def __init__(self, rng, amplitude, fps):
        self.rng, self.fps = rng, fps
        self.state = np.zeros((3, 2))
        self.amp = amplitude
        self.f = rng.uniform(0.3, 1.0, 3)
        self.zeta = rng.uniform(0.2, 0.5, 3)
        self.gust = np.zeros(3)
        self.drift = rng.uniform(-0.2, 0.2) * math.pi / 180
        self.pos = np.zeros(3)
        self.pos_v = np.zeros(3)

    def step(self, i):
        dt = 1.0 / self.fps
        w = 2 * math.pi * self.f
        if self.rng.random() < 0.01:
            self.gust = self.rng.normal(0, self.amp, 3)
        self.gust *= 0.97
        x, v = self.state[:, 0], self.state[:, 1]
        force = self.rng.normal(0, 1, 3) * w * w * self.amp * 0.6
        a = -w * w * (x - self.gust) - 2 * self.zeta * w * v + force
        v = v + a * dt
        x = x + v * dt
        self.state[:, 0], self.state[:, 1] = x, v
        self.pos_v = 0.98 * self.pos_v + self.rng.normal(0, 0.004, 3)
        self.pos = np.clip(self.pos + self.pos_v * dt, -0.1, 0.1)
        yaw = 0.6 * x[2] + self.drift * i * dt
        return yaw, x[0], x[1], self.pos.copy()


# ---------------------------------------------------------------------------
# one sequence


def render(path, kind, seed, w, h, waggle=None):
    """Renders one sequence; `waggle` (bearing, distance) for a waggle dance."""
    rng = np.random.default_rng(seed)
    indoor = rng.random() < 0.5
    fps = int(rng.choice([25, 30]))
    cam = Camera(w, h)
    scene = Scene(rng, indoor, cam)
    distance = rng.uniform(4.0, 11.0)
    size = rng.uniform(1.6, 2.4)
    # A forager dances its waggle facing its follower.
    off_axis = 10 if waggle else 55
    view = rng.uniform(-off_axis, off_axis) * math.pi / 180
    roll_in_plane = rng.uniform(0, 2 * math.pi)
    sway_deg = rng.uniform(0.3, 2.5)
    noise = rng.uniform(2.0, 6.0)
    pillar = rng.random() < 0.5
    clutter = rng.choice(["nothing", "hovering", "crossing"])
    codec = ("h264", int(rng.uniform(500_000, 1_500_000))) if rng.random() < 0.5 else ("mpeg4", int(rng.integers(4, 9)))
    eye = np.array([0.0, 0.0, 1.5])
    centre = np.array([0.0, distance, 1.5 + rng.uniform(-0.3, 0.3)])
    ex = np.array([math.cos(view), math.sin(view), 0.0])
    ez = np.array([0.0, 0.0, 1.0])
    reach = 0.85 * distance + 1.0
    path_uv = fly_waggle(*waggle, fps, rng) if waggle else fly(kind, size, fps, rng, reach)
    # A waggle's angle is its message: only the shapes are turned in their plane.
    if kind not in ("cross", "waggle"):
        c, s = math.cos(roll_in_plane), math.sin(roll_in_plane)
        path_uv = path_uv @ np.array([[c, s], [-s, c]])
    if pillar:
        u = rng.uniform(-0.3, 0.3) * size
        along = rng.uniform(0.35, 0.7)
        target = centre + u * ex
        radius = max(0.03, rng.uniform(0.08, 0.2) * size * along / 2)
        scene.poles.append((target[0] * along, target[1] * along, radius,
                            rng.choice([[120, 118, 112], [60, 70, 90], [150, 150, 150]]).tolist()))
    lead_in, lead_out = int(1.2 * fps), int(0.6 * fps)
    frames = lead_in + len(path_uv) + lead_out
    sway = Sway(rng, sway_deg * math.pi / 180, fps)
    other_start = lead_in + int(rng.uniform(0.1, 0.6) * len(path_uv))
    other_depth = distance * rng.uniform(0.6, 1.4)
    other_dir = rng.choice([-1.0, 1.0])
    other_speed = rng.uniform(1.0, 2.0)
    hover_spot = np.array([rng.uniform(-0.5, 0.5) * distance, distance + rng.uniform(3, 6), 1.0])
    gain = 1.0
    vignette = None
    truth = []
    first_pose = None
    q = ["-q:v", str(codec[1])] if codec[0] == "mpeg4" else ["-b:v", str(codec[1]), "-maxrate", str(codec[1]), "-bufsize", str(codec[1] // 2)]
    enc = ["libx264", "-preset", "veryfast", "-profile:v", "baseline", "-g", str(fps)] if codec[0] == "h264" else ["mpeg4", "-g", str(fps)]
    proc = subprocess.Popen(
        ["ffmpeg", "-loglevel", "error", "-y", "-f", "rawvideo", "-pix_fmt", "bgr24", "-s", f"{w}x{h}",
         "-r", str(fps), "-i", "-", "-c:v", *enc, *q, "-pix_fmt", "yuv420p", path],
        stdin=subprocess.PIPE)
    hidden = 0
    # Gaussian noise from a bank of frames, shifted at random each frame: far
    # cheaper than fresh draws, and no pixel sees the same sequence twice.
    bank = rng.normal(0, 1, (4, h + 16, w + 16, 3)).astype(np.float32)
    for i in range(frames):
        yaw, pitch, roll, wob = sway.step(i)
        r = rot(yaw, pitch, roll)
        t = eye + wob
        if first_pose is None:
            first_pose = (r, t)
        img = scene.render(cam, r, t)
        k = i - lead_in
        tr = None
        if clutter == "hovering":
            draw_drone(img, cam, r, t, hover_spot + np.array([0.05 * math.sin(i / fps), 0, 0]), 0.5, 0.0, [hover_spot])
        if clutter == "crossing" and i >= other_start:
            x = -other_dir * (0.9 * other_depth + 1) + other_dir * other_speed * (i - other_start) / fps
            p = np.array([x, other_depth, 1.5 + 0.4 * math.sin(i / fps)])
            draw_drone(img, cam, r, t, p, 0.0, 0.05, [p - np.array([other_dir * other_speed / fps * f, 0, 0]) for f in (0.0, 0.5)])
        if 0 <= k < len(path_uv):
            uv = path_uv[k]
            prev = path_uv[max(0, k - 1)]
            p = centre + uv[0] * ex + uv[1] * ez
            pp = centre + prev[0] * ex + prev[1] * ez
            vel = (p - pp) * fps
            tilt = float(np.clip(np.linalg.norm(vel) * 0.12, 0, 0.25))
            heading = math.atan2(vel[1], vel[0]) if np.linalg.norm(vel) > 0.05 else 0.0
            draw_drone(img, cam, r, t, p, heading, tilt, [pp + (p - pp) * f for f in (0.0, 0.33, 0.67, 1.0)])
            px, z = cam.project(first_pose[0], first_pose[1], p[None, :])
            if np.isfinite(px[0, 0]):
                tr = [float(px[0, 0]), float(px[0, 1])]
            for pole in scene.poles:
                # Hidden if the line of sight passes the pole's axis nearer than its radius.
                d = p - t
                s = ((pole[0] - t[0]) * d[0] + (pole[1] - t[1]) * d[1]) / (d[0] ** 2 + d[1] ** 2)
                if 0 < s < 1 and math.hypot(t[0] + s * d[0] - pole[0], t[1] + s * d[1] - pole[1]) < pole[2]:
                    hidden += 1
        truth.append(tr)
        frame = cam.distort(img)
        frame = cv2.GaussianBlur(frame, (3, 3), 0.6)
        if vignette is None:
            yy, xx = np.mgrid[0:h, 0:w]
            rr = ((xx - w / 2) ** 2 + (yy - h / 2) ** 2) / ((w / 2) ** 2 + (h / 2) ** 2)
            vignette = (1.0 - 0.35 * rr)[..., None].astype(np.float32)
        gain = 0.97 * gain + 0.03 * (1.0 + rng.normal(0, 0.15))
        flicker = 1.0 + rng.normal(0, 0.01)
        b, dy, dx = rng.integers(0, 4), rng.integers(0, 16), rng.integers(0, 16)
        out = frame.astype(np.float32) * vignette * gain * flicker + noise * bank[b, dy:dy + h, dx:dx + w]
        proc.stdin.write(np.clip(out, 0, 255).astype(np.uint8).tobytes())
    proc.stdin.close()
    if proc.wait() != 0:
        sys.exit(f"ffmpeg failed on {path}")
    dance = sum(1 for x in truth if x is not None)
    attributes = {
        "distance_m": distance, "view_deg": abs(view) * 180 / math.pi, "sway_deg": sway_deg,
        "noise": noise, "environment": "indoor" if indoor else "outdoor", "clutter": clutter,
        "pillar": pillar, "codec": codec[0], "fps": fps,
    }
    if pillar:
        attributes["occluded"] = hidden / max(1, dance)
    if codec[0] == "h264":
        attributes["h264_mbit"] = codec[1] / 1e6
    else:
        attributes["mpeg4_q"] = codec[1]
    severe = [sway_deg >= 1.5, distance >= 8.0, abs(view) * 180 / math.pi >= 40, pillar,
              clutter == "crossing", (codec[0] == "h264" and codec[1] < 800_000) or (codec[0] == "mpeg4" and codec[1] >= 7)]
    return truth, attributes, sum(severe) >= 2


def render_job(job):
    path, kind, seed, w, h, place = job
    return render(path, kind, seed, w, h, place)


def add_video(folder, videos, n, pattern, kind, place, truth, attributes, hard):
    """Writes sequence n's truth beside it and lists it for the manifest."""
    name = f"independent-{n:03d}-{kind}.mp4"
    truth_name = name.replace(".mp4", ".truth.json")
    with open(os.path.join(folder, truth_name), "w") as f:
        json.dump(truth, f)
    video = {"file": name, "pattern": pattern, "kind": kind, "hard": hard,
             "attributes": attributes, "truth": truth_name}
    if place:
        video["waggle"] = {"bearing_deg": place[0], "distance_m": place[1]}
    videos.append(video)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("dir")
    parser.add_argument("--per-class", type=int, default=12)
    parser.add_argument("--waggles", type=int, default=0)
    parser.add_argument("--jobs", type=int, default=1, help="sequences rendered at once")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--size", default="640x360")
    args = parser.parse_args()
    w, h = (int(v) for v in args.size.split("x"))
    os.makedirs(args.dir, exist_ok=True)
    videos = []
    jobs = []
    for pattern in ["triangle", "circle", "rectangle", "none"]:
        for i in range(args.per_class):
            kind = pattern if pattern != "none" else KINDS_NONE[i % len(KINDS_NONE)]
            jobs.append((pattern, kind, args.seed * 100_003 + len(jobs), None))
    # After the shapes, so that a shape's seed does not depend on --waggles;
    # places drawn from their own generator, bearings all round, 3 to 30 m.
    places = np.random.default_rng(args.seed * 7_919 + 1)
    for i in range(args.waggles):
        place = (float(places.uniform(0, 360)), float(places.uniform(3, 30)))
        jobs.append(("waggle", "waggle", args.seed * 100_003 + 50_000 + i, place))
    work = [(os.path.join(args.dir, f"independent-{n:03d}-{kind}.mp4"), kind, seed, w, h, place)
            for n, (_, kind, seed, place) in enumerate(jobs)]
    with multiprocessing.Pool(max(1, args.jobs)) as pool:
        # Each sequence is drawn from its own seed: the same files at any --jobs.
        rendered = pool.imap(render_job, work)
        for n, ((pattern, kind, _, place), (truth, attributes, hard)) in enumerate(zip(jobs, rendered)):
            add_video(args.dir, videos, n, pattern, kind, place, truth, attributes, hard)
            print(f"{n + 1}/{len(jobs)} {os.path.basename(work[n][0])}", file=sys.stderr)
    manifest = {
        "name": f"independent-seed{args.seed}",
        "generator": f"bench/python/field_render.py --seed {args.seed} (an independent renderer: "
                     "planar compositing, plumb-bob lens, dynamics-driven flight, ffmpeg CLI)",
        "videos": videos,
    }
    with open(os.path.join(args.dir, "manifest.json"), "w") as f:
        json.dump(manifest, f, indent=1)


if __name__ == "__main__":
    main()
