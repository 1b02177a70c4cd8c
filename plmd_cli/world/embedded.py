"""The embedded simulator: Embree ray casting of a Scene, one ray per pixel, on the CPU.

Frames follow plmd_cli.world.types: heading 0 looks along +x, counter-clockwise positive; camera
elevation positive looks up. Depth is z-depth (distance along the optical axis, as a depth
camera reports), 0 outside [min_depth, max_depth]. RGB is the hit surface's procedural texture
(per-instance patterns, see mesh.make_textures) under fixed directional light plus a headlight.

Motion is checked against scene.navigable (which already accounts for the agent radius). A blocked
move_forward first goes as far as it can along the heading, then slides along whichever axis
component of the rest is still free - close to habitat-sim's navmesh sliding for walls that are
axis-aligned, which is what procedural houses have. `collided` is set whenever the agent did not
end where an unobstructed step would have put it.

Optional noise (off by default; simple Gaussian stand-ins for the LoCoBot models SemExp uses):
actuation noise perturbs the executed motion, pose noise perturbs the odometry the agent reports.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from plmd_cli.core.errors import PlmdError
from plmd_cli.world.mesh import STRUCTURE_MATERIALS, TEXTURE_SIZE
from plmd_cli.world.scene import Scene
from plmd_cli.world.types import Action, AgentSpec, Observation, Pose, SensorSpec

_N_STRUCT = len(STRUCTURE_MATERIALS)
_LIGHT = np.array([0.35, 0.55, 0.76], np.float32) / np.linalg.norm([0.35, 0.55, 0.76])


@dataclass(frozen=True)
class ActuationNoise:
    forward_std_m: float = 0.025  # 10 % of a 0.25 m step
    lateral_std_m: float = 0.01
    turn_std_deg: float = 1.5


@dataclass(frozen=True)
class PoseNoise:
    """Odometry error added per executed action (accumulates, like wheel odometry)."""

    xy_std_m: float = 0.01
    heading_std_deg: float = 0.5


class _Camera:
    """Per-pixel ray directions in the camera frame and the ray-length -> z-depth factor."""

    def __init__(self, sensor: SensorSpec) -> None:
        if sensor.width < 1 or sensor.height < 1 or not (1.0 <= sensor.hfov_deg < 179.0):
            raise PlmdError(f"sensor {sensor} is invalid; use a positive size and 1 <= hfov < 179 degrees.")
        f = sensor.focal_px
        cols = (np.arange(sensor.width) + 0.5 - sensor.width / 2) / f
        rows = (np.arange(sensor.height) + 0.5 - sensor.height / 2) / f
        xn, yn = np.meshgrid(cols, rows)  # (H, W): right, down
        self.xn = xn.ravel().astype(np.float32)
        self.yn = yn.ravel().astype(np.float32)
        norm = np.sqrt(1 + self.xn**2 + self.yn**2)
        self.zfac = (1.0 / norm).astype(np.float32)
        self.local = np.stack([np.ones_like(self.xn), self.xn, -self.yn], axis=1) / norm[:, None]  # (fwd, right, up)
        self.shape = (sensor.height, sensor.width)


def camera_basis(heading: float, elevation: float) -> np.ndarray:
    """3x3 rows: forward, right, up in world coordinates."""
    ch, sh, ce, se = math.cos(heading), math.sin(heading), math.cos(elevation), math.sin(elevation)
    fwd = np.array([ch * ce, sh * ce, se])
    right = np.array([sh, -ch, 0.0])
    up = np.cross(right, fwd)
    return np.stack([fwd, right, up]).astype(np.float32)


_CAMERAS: dict[SensorSpec, _Camera] = {}


def _camera(sensor: SensorSpec) -> _Camera:
    cam = _CAMERAS.get(sensor)
    if cam is None:
        cam = _CAMERAS[sensor] = _Camera(sensor)
    return cam


def _face_table(scene: Scene) -> np.ndarray:
    """(F, 9) float32 per face: texture axes u, v (already divided by the texel size) and normal.
    One gather per frame instead of five."""
    table = getattr(scene, "_render_face_table", None)
    if table is None:
        texel = np.where(scene.face_material < _N_STRUCT, 0.04, 0.02).astype(np.float32)[:, None]  # 1.28 / 0.64 m tiles
        table = np.ascontiguousarray(
            np.concatenate([scene.face_t1 / texel, scene.face_t2 / texel, scene.face_normal], axis=1), dtype=np.float32
        )
        scene._render_face_table = table
        scene._render_tex_flat = np.ascontiguousarray(scene.textures.reshape(-1, 3))
        scene._render_mat_base = (scene.face_material.astype(np.int32) * TEXTURE_SIZE * TEXTURE_SIZE)
        assert TEXTURE_SIZE & (TEXTURE_SIZE - 1) == 0
    return table


def render(scene: Scene, pose: Pose, sensor: SensorSpec = SensorSpec()):
    """(rgb uint8 (H,W,3), depth float32 (H,W), semantic int16 (H,W), instance int32 (H,W)) at `pose`."""
    cam = _camera(sensor)
    table = _face_table(scene)
    basis = camera_basis(pose.heading, pose.elevation)
    # Elementwise rather than `local @ basis`: BLAS threads make that matmul 50x slower under load.
    loc = cam.local
    dirs = loc[:, 0:1] * basis[0] + loc[:, 1:2] * basis[1] + loc[:, 2:3] * basis[2]  # (N, 3) float32
    origin = np.array([pose.x, pose.y, sensor.camera_height_m], np.float32)
    t, prim = scene.raycaster.cast(np.broadcast_to(origin, dirs.shape), dirs)
    hit = prim >= 0
    p = np.where(hit, prim, 0)
    inst = scene.face_instance[p]
    inst[~hit] = 0
    sem = scene.instance_category[inst]
    t[~hit] = 0.0
    depth = t * cam.zfac
    depth[(depth < sensor.min_depth_m) | (depth > sensor.max_depth_m)] = 0.0
    # Texture lookup in the face's tangent frame (TEXTURE_SIZE is a power of two: & wraps), then shading.
    fd = table[p]  # (N, 9)
    pts = dirs * t[:, None]
    pts += origin
    mask = TEXTURE_SIZE - 1
    u = np.floor(np.einsum("nd,nd->n", pts, fd[:, 0:3])).astype(np.int32) & mask
    v = np.floor(np.einsum("nd,nd->n", pts, fd[:, 3:6])).astype(np.int32) & mask
    color = scene._render_tex_flat[scene._render_mat_base[p] + (v * TEXTURE_SIZE + u)]
    n = fd[:, 6:9]
    ndotd = np.einsum("nd,nd->n", n, dirs)
    lit = n[:, 0] * _LIGHT[0] + n[:, 1] * _LIGHT[1] + n[:, 2] * _LIGHT[2]
    lit = np.where(ndotd > 0, -lit, lit)  # two-sided: the side facing the camera is lit
    shade = (0.30 + 0.35 * np.abs(ndotd) + 0.35 * np.maximum(lit, 0.0)) / (1.0 + 0.04 * t)
    shade[~hit] = 0.0
    rgb = np.minimum(color * shade[:, None], 255.0).astype(np.uint8)
    H, W = cam.shape
    return rgb.reshape(H, W, 3), depth.reshape(H, W), sem.reshape(H, W), inst.reshape(H, W)


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


class EmbeddedSimulator:
    """Simulator protocol (plmd_cli.world.types.Simulator) over a Scene."""

    def __init__(
        self,
        sensor: SensorSpec = SensorSpec(),
        agent: AgentSpec = AgentSpec(),
        segmentation=None,
        actuation_noise: bool | ActuationNoise = False,
        pose_noise: bool | PoseNoise = False,
        seed: int = 0,
    ) -> None:
        self.sensor = sensor
        self.agent = agent
        self.segmentation = segmentation
        self.actuation_noise = ActuationNoise() if actuation_noise is True else (actuation_noise or None)
        self.pose_noise = PoseNoise() if pose_noise is True else (pose_noise or None)
        self.seed = seed
        self.rng = np.random.default_rng(seed)
        self.scene: Scene | None = None
        self._true: Pose | None = None
        self._belief: Pose | None = None
        self.steps = 0
        self.stopped = False
        _camera(sensor)  # validate early

    # -- protocol
    def reset(self, scene: Scene, start: Pose) -> Observation:
        if start.x != start.x or not scene.is_navigable(start.x, start.y):
            cell = scene.nearest_navigable_cell(start.x, start.y, max_cells=5)
            if cell is None:
                raise PlmdError(f"start pose ({start.x:.2f}, {start.y:.2f}) is not on navigable floor of scene {scene.name!r}; use scene.sample_start(rng).")
            x, y = scene.grid.cell_to_world(*cell)
            start = Pose(x, y, start.heading, start.elevation)
        self.scene = scene
        self._true = Pose(float(start.x), float(start.y), _wrap(float(start.heading)), float(start.elevation))
        self._belief = self._true
        self.steps = 0
        self.stopped = False
        return self._observe(False)

    def step(self, action: Action | str) -> Observation:
        if self.scene is None:
            raise PlmdError("the simulator has no scene; call reset(scene, start) first.")
        try:
            action = Action(action)
        except ValueError:
            raise PlmdError(f"unknown action {action!r}; use one of {[a.value for a in Action]}.") from None
        p = self._true
        collided = False
        fwd, lat, dth, new_elev = 0.0, 0.0, 0.0, p.elevation
        if action is Action.MOVE_FORWARD:
            fwd = self.agent.forward_step_m
            if self.actuation_noise:
                fwd += self.rng.normal(0, self.actuation_noise.forward_std_m)
                lat = self.rng.normal(0, self.actuation_noise.lateral_std_m)
        elif action in (Action.TURN_LEFT, Action.TURN_RIGHT):
            dth = math.radians(self.agent.turn_deg) * (1 if action is Action.TURN_LEFT else -1)
            if self.actuation_noise:
                dth += math.radians(self.rng.normal(0, self.actuation_noise.turn_std_deg))
        elif action in (Action.LOOK_UP, Action.LOOK_DOWN):
            step = math.radians(self.agent.tilt_deg) * (1 if action is Action.LOOK_UP else -1)
            lim = math.radians(self.agent.max_tilt_deg)
            new_elev = float(np.clip(p.elevation + step, -lim, lim))
        else:
            self.stopped = True
        if fwd or lat:
            c, s = math.cos(p.heading), math.sin(p.heading)
            dx, dy = c * fwd - s * lat, s * fwd + c * lat
            (nx, ny), collided = self._move(p.x, p.y, dx, dy)
        else:
            nx, ny = p.x, p.y
        new = Pose(nx, ny, _wrap(p.heading + dth), new_elev)
        self._update_belief(p, new)
        self._true = new
        self.steps += 1
        return self._observe(collided)

    def geodesic_distance(self, a_xy, b_xy) -> float:
        """Shortest navigable path (m) from a to b, or to the nearest of several b ((K, 2)); inf if
        unreachable. One fast-marching field over the scene's navigable cells, cached by target set."""
        if self.scene is None:
            raise PlmdError("the simulator has no scene; call reset(scene, start) first.")
        targets = np.atleast_2d(np.asarray(b_xy, dtype=np.float64))
        if targets.size == 0:
            return math.inf
        start = self.scene.nearest_navigable_cell(float(a_xy[0]), float(a_xy[1]))
        if start is None:
            return math.inf
        return float(self.scene.geodesic_field(targets[:, :2])[start])

    # -- helpers
    @property
    def true_pose(self) -> Pose:
        return self._true

    def _free_fraction(self, x, y, dx, dy) -> float:
        """Largest fraction of (dx, dy) the agent can travel from (x, y) in 1 cm samples."""
        length = math.hypot(dx, dy)
        n = max(2, int(math.ceil(length / 0.01)))
        f = np.arange(1, n + 1) / n
        g = self.scene.grid
        r, c = g.world_to_cell(x + f * dx, y + f * dy)
        ok = g.in_bounds(r, c)
        free = np.zeros(n, bool)
        free[ok] = self.scene.navigable[r[ok], c[ok]]
        if free.all():
            return 1.0
        first_bad = int(np.argmin(free))
        return float(f[first_bad - 1]) if first_bad > 0 else 0.0

    def _move(self, x, y, dx, dy):
        frac = self._free_fraction(x, y, dx, dy)
        if frac >= 1.0:
            return (x + dx, y + dy), False
        px, py = x + frac * dx, y + frac * dy
        rx, ry = (1 - frac) * dx, (1 - frac) * dy
        for cx, cy in sorted(((rx, 0.0), (0.0, ry)), key=lambda v: -abs(v[0] + v[1])):
            if abs(cx + cy) < 1e-4:
                continue
            g = self._free_fraction(px, py, cx, cy)
            if g > 0:
                return (px + g * cx, py + g * cy), True
        return (px, py), True

    def _update_belief(self, old: Pose, new: Pose) -> None:
        """Odometry: the true motion in the agent's frame, plus noise, composed onto the belief."""
        c, s = math.cos(old.heading), math.sin(old.heading)
        dxw, dyw = new.x - old.x, new.y - old.y
        fwd, lat = c * dxw + s * dyw, -s * dxw + c * dyw
        dth = _wrap(new.heading - old.heading)
        if self.pose_noise and (fwd or lat or dth):
            fwd += self.rng.normal(0, self.pose_noise.xy_std_m)
            lat += self.rng.normal(0, self.pose_noise.xy_std_m)
            dth += math.radians(self.rng.normal(0, self.pose_noise.heading_std_deg))
        b = self._belief
        cb, sb = math.cos(b.heading), math.sin(b.heading)
        self._belief = Pose(b.x + cb * fwd - sb * lat, b.y + sb * fwd + cb * lat, _wrap(b.heading + dth), new.elevation)

    def _observe(self, collided: bool) -> Observation:
        rgb, depth, sem, inst = render(self.scene, self._true, self.sensor)
        if self.segmentation is not None:
            sem = self.segmentation.apply(sem, inst, self.scene, self.rng)
        return Observation(
            rgb=rgb, depth=depth, semantic=sem, instance=inst, pose=self._belief, true_pose=self._true,
            collided=collided, info={"step": self.steps, "stopped": self.stopped, "scene": self.scene.name},
        )
