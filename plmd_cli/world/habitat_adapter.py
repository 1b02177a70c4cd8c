"""The Simulator protocol over habitat-sim (HM3D / MP3D scenes), imported lazily.

habitat-sim cannot be installed from PyPI; with it installed (conda), this adapter gives the
same reset/step/Observation interface as the embedded simulator, so mapping, data collection
and navigation run unchanged on real scans. Frames: habitat is y-up with -z forward; plmd is z-up,
x/y horizontal. We map habitat (x, y, z) -> plmd (x, -z, y), and a habitat yaw about +y to a
plmd heading (heading 0 = plmd +x = habitat +x; habitat's agent looks along -z at yaw 0, so
heading = yaw + pi/2).
"""

from __future__ import annotations

import math

import numpy as np

from plmd_cli.core.errors import PlmdError
from plmd_cli.world.types import Action, AgentSpec, Observation, Pose, SensorSpec

INSTALL_HINT = (
    "habitat-sim is not installed; install it with `conda install habitat-sim -c conda-forge -c aihabitat` "
    "(or keep using the embedded world, the default)."
)


def habitat_position(x: float, y: float, height: float = 0.0) -> list[float]:
    """plmd (x, y) on the floor at `height` -> habitat [x, y_up, z]."""
    return [float(x), float(height), float(-y)]


def plmd_xy(position) -> tuple[float, float]:
    """habitat [x, y_up, z] -> plmd (x, y)."""
    return float(position[0]), float(-position[2])


def habitat_rotation(heading: float, elevation: float = 0.0) -> list[float]:
    """plmd heading and camera elevation (radians) -> habitat quaternion [x, y, z, w]:
    a yaw about +y (yaw = heading - pi/2, habitat looks along -z) followed by a pitch about the
    camera's +x (positive looks up)."""
    yaw = heading - math.pi / 2
    cy, sy, cp, sp = math.cos(yaw / 2), math.sin(yaw / 2), math.cos(elevation / 2), math.sin(elevation / 2)
    # q_yaw (0, sy, 0, cy) times q_pitch (sp, 0, 0, cp)
    return [cy * sp, sy * cp, -sy * sp, cy * cp]


def plmd_orientation(rotation) -> tuple[float, float]:
    """habitat quaternion [x, y, z, w] -> (plmd heading in (-pi, pi], camera elevation)."""
    x, y, z, w = (float(v) for v in rotation)
    n = math.sqrt(x * x + y * y + z * z + w * w) or 1.0
    x, y, z, w = x / n, y / n, z / n, w / n
    # the camera's forward axis -z rotated by the quaternion
    fx = -(2 * (x * z + w * y))
    fy = -(2 * (y * z - w * x))
    fz = -(1 - 2 * (x * x + y * y))
    heading = math.atan2(-fz, fx)  # plmd (x, y) = habitat (x, -z)
    return heading, math.asin(max(-1.0, min(1.0, fy)))


def plmd_heading(rotation) -> float:
    """habitat quaternion [x, y, z, w] -> plmd heading in (-pi, pi]."""
    return plmd_orientation(rotation)[0]


def _import_habitat():
    try:
        import habitat_sim  # noqa: F401
    except ImportError as e:
        raise PlmdError(INSTALL_HINT) from e
    return habitat_sim


class HabitatSimulator:
    """reset(scene_path, start) / step(action) over habitat_sim.Simulator.

    scene: a path to a habitat scene (.glb / .basis.glb) or a scene id inside `scene_dataset`.
    categories: the category list the semantic frame indexes (default palette order); habitat
    semantic object categories are matched to it by name through `category_index`.
    """

    def __init__(self, sensor: SensorSpec = SensorSpec(), agent: AgentSpec = AgentSpec(), *, scene_dataset: str | None = None,
                 categories: list[str] | None = None, segmentation=None, seed: int = 0, gpu_device_id: int = 0) -> None:
        self._hs = _import_habitat()
        self.sensor, self.agent = sensor, agent
        self.scene_dataset = scene_dataset
        self.segmentation = segmentation
        self.seed = seed
        self.gpu_device_id = gpu_device_id
        self.rng = np.random.default_rng(seed)
        if categories is None:
            from plmd_cli.labelmap import DEFAULT_PALETTE, load_palette

            categories = list(load_palette(DEFAULT_PALETTE).categories)
        self.categories = list(categories)
        self._sim = None
        self._scene_id: str | None = None
        self._object_category = np.zeros(0, np.int16)
        self.instance_category = self._object_category
        self.steps = 0

    def _config(self, scene_id: str):
        hs = self._hs
        backend = hs.SimulatorConfiguration()
        backend.scene_id = scene_id
        if self.scene_dataset:
            backend.scene_dataset_config_file = self.scene_dataset
        backend.random_seed = self.seed
        backend.gpu_device_id = self.gpu_device_id
        specs = []
        for uuid, kind in (("rgb", hs.SensorType.COLOR), ("depth", hs.SensorType.DEPTH), ("semantic", hs.SensorType.SEMANTIC)):
            s = hs.CameraSensorSpec()
            s.uuid, s.sensor_type = uuid, kind
            s.resolution = [self.sensor.height, self.sensor.width]
            s.position = [0.0, self.sensor.camera_height_m, 0.0]
            s.hfov = self.sensor.hfov_deg
            specs.append(s)
        ag = hs.agent.AgentConfiguration()
        ag.radius = self.agent.radius_m
        ag.sensor_specifications = specs
        act = hs.agent.ActuationSpec
        ag.action_space = {
            "move_forward": hs.agent.ActionSpec("move_forward", act(amount=self.agent.forward_step_m)),
            "turn_left": hs.agent.ActionSpec("turn_left", act(amount=self.agent.turn_deg)),
            "turn_right": hs.agent.ActionSpec("turn_right", act(amount=self.agent.turn_deg)),
            "look_up": hs.agent.ActionSpec("look_up", act(amount=self.agent.tilt_deg)),
            "look_down": hs.agent.ActionSpec("look_down", act(amount=self.agent.tilt_deg)),
        }
        return hs.Configuration(backend, [ag])

    def _load(self, scene_id: str) -> None:
        if self._sim is not None and scene_id == self._scene_id:
            return
        if self._sim is not None:
            self._sim.close()
        self._sim = self._hs.Simulator(self._config(scene_id))
        self._scene_id = scene_id
        from plmd_cli.labelmap import DEFAULT_PALETTE, load_palette

        palette = load_palette(DEFAULT_PALETTE)
        objs = self._sim.semantic_scene.objects if self._sim.semantic_scene is not None else []
        n = max([0] + [int(o.semantic_id) for o in objs if o is not None]) + 1
        table = np.full(n, -1, np.int16)
        for o in objs:
            if o is None or o.category is None:
                continue
            try:
                name = palette.categories[palette.category_index(o.category.name())]
            except PlmdError:
                continue
            if name in self.categories:
                table[int(o.semantic_id)] = self.categories.index(name)
        self.instance_category = table
        self._elevation = 0.0

    def reset(self, scene, start: Pose) -> Observation:
        self._load(str(scene))
        state = self._hs.AgentState()
        state.position = np.array(habitat_position(start.x, start.y), np.float32)
        yaw = start.heading - math.pi / 2
        state.rotation = self._hs.utils.common.quat_from_angle_axis(yaw, np.array([0.0, 1.0, 0.0]))
        agent = self._sim.get_agent(0)
        snapped = self._sim.pathfinder.snap_point(state.position)
        state.position = np.asarray(snapped, np.float32)
        agent.set_state(state)
        self._elevation = 0.0
        for _ in range(int(round(abs(start.elevation) / math.radians(self.agent.tilt_deg)))):
            self._sim.step("look_up" if start.elevation > 0 else "look_down")
            self._elevation += math.copysign(math.radians(self.agent.tilt_deg), start.elevation)
        self.steps = 0
        return self._observe(self._sim.get_sensor_observations(), False)

    def step(self, action: Action | str) -> Observation:
        if self._sim is None:
            raise PlmdError("the habitat simulator has no scene; call reset(scene, start) first.")
        action = Action(action)
        if action is Action.STOP:
            obs, collided = self._sim.get_sensor_observations(), False
        else:
            lim = math.radians(self.agent.max_tilt_deg)
            tilt = math.radians(self.agent.tilt_deg)
            if action is Action.LOOK_UP and self._elevation + tilt > lim + 1e-6:
                obs = self._sim.get_sensor_observations()
            elif action is Action.LOOK_DOWN and self._elevation - tilt < -lim - 1e-6:
                obs = self._sim.get_sensor_observations()
            else:
                obs = self._sim.step(action.value)
                if action is Action.LOOK_UP:
                    self._elevation += tilt
                elif action is Action.LOOK_DOWN:
                    self._elevation -= tilt
            collided = bool(obs.get("collided", False)) if isinstance(obs, dict) else False
        self.steps += 1
        return self._observe(obs, collided)

    def geodesic_distance(self, a_xy, b_xy) -> float:
        """habitat-sim's navmesh shortest path (m) from a to b, or to the nearest of several b."""
        if self._sim is None:
            raise PlmdError("the habitat simulator has no scene; call reset(scene, start) first.")
        targets = np.atleast_2d(np.asarray(b_xy, dtype=np.float64))
        height = float(self._sim.get_agent(0).get_state().position[1])
        path = self._hs.MultiGoalShortestPath()
        path.requested_start = np.array(habitat_position(a_xy[0], a_xy[1], height), np.float32)
        path.requested_ends = [np.array(habitat_position(x, y, height), np.float32) for x, y in targets[:, :2]]
        if not self._sim.pathfinder.find_path(path):
            return math.inf
        return float(path.geodesic_distance)

    def _pose(self) -> Pose:
        st = self._sim.get_agent(0).get_state()
        q = st.rotation
        heading = plmd_heading([q.x, q.y, q.z, q.w])
        return Pose(float(st.position[0]), float(-st.position[2]), heading, self._elevation)

    def _observe(self, obs, collided: bool) -> Observation:
        rgb = np.asarray(obs["rgb"])[..., :3].astype(np.uint8)
        depth = np.asarray(obs["depth"], np.float32).squeeze()
        depth[(depth < self.sensor.min_depth_m) | (depth > self.sensor.max_depth_m)] = 0.0
        inst = np.asarray(obs["semantic"]).astype(np.int32).squeeze()
        safe = np.clip(inst, 0, len(self.instance_category) - 1) if len(self.instance_category) else np.zeros_like(inst)
        sem = self.instance_category[safe].astype(np.int16) if len(self.instance_category) else np.full(inst.shape, -1, np.int16)
        if self.segmentation is not None:
            sem = self.segmentation.apply(sem, inst, self, self.rng)
        pose = self._pose()
        return Observation(rgb, depth, sem, inst, pose, pose, collided, {"step": self.steps, "scene": self._scene_id})

    def close(self) -> None:
        if self._sim is not None:
            self._sim.close()
            self._sim = None
