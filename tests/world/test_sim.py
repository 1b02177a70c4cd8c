import math

import numpy as np
import pytest

from plmd_cli.core.errors import PlmdError
from plmd_cli.world import EmbeddedSimulator, SegmentationNoise, render, render_goal_image
from plmd_cli.world.sources import generate_scene
from plmd_cli.world.types import Action, Pose, SensorSpec, Simulator

from .worlds import box_room_scene, pole_scene


@pytest.fixture(scope="module")
def room():
    return box_room_scene()


def test_wall_depth_is_z_depth_within_1cm(room):
    # Floor spans x in [0, 4]; the +x wall's face is at x = 4.0. From x = 1.5 it is 2.5 m away.
    sensor = SensorSpec()
    rgb, depth, sem, inst = render(room, Pose(1.5, 2.0, 0.0), sensor)
    H, W = depth.shape
    band = depth[H // 2 - 20 : H // 2 + 20, 20 : W - 20]  # off-axis pixels too: z-depth, not ray length
    assert np.abs(band - 2.5).max() < 0.01
    assert rgb.shape == (120, 160, 3) and rgb.dtype == np.uint8 and sem.dtype == np.int16
    assert (sem == -1).all() and (inst == 0).all()


def test_depth_range_limits(room):
    # Facing the wall 0.3 m away: nearer than min_depth -> 0.
    _, depth, _, _ = render(room, Pose(3.7, 2.0, 0.0), SensorSpec())
    assert (depth[40:80, 40:120] == 0).all()


@pytest.mark.parametrize("bearing", [-30.0, -12.0, 0.0, 20.0, 35.0])
def test_hfov_geometry_object_lands_at_expected_column(bearing):
    s = pole_scene(bearing)
    sensor = SensorSpec()
    _, _, sem, inst = render(s, Pose(0.0, 0.0, 0.0), sensor)
    cols = np.nonzero((inst == 1).any(axis=0))[0]
    assert len(cols) > 0
    expected = sensor.width / 2 - sensor.focal_px * math.tan(math.radians(bearing))  # left = positive bearing
    assert abs(cols.mean() + 0.5 - expected) < 1.0
    assert (sem[inst == 1] == 0).all()  # 'chair' is category 0


def test_walls_block_motion_and_slide(room):
    sim = EmbeddedSimulator()
    assert isinstance(sim, Simulator)
    sim.reset(room, Pose(2.0, 2.0, 0.0))
    collided = []
    for _ in range(15):
        obs = sim.step(Action.MOVE_FORWARD)
        collided.append(obs.collided)
        assert obs.true_pose.x <= 4.0 - 0.18 + 1e-6
    assert collided[0] is False and collided[-1] is True
    x_stuck = obs.true_pose.x
    # Heading 45 degrees into the wall: blocked along x but slides along +y.
    sim.reset(room, Pose(x_stuck, 1.0, math.radians(45)))
    obs = sim.step("move_forward")
    assert obs.collided and obs.true_pose.y > 1.1 and obs.true_pose.x <= 4.0 - 0.18 + 1e-6


def test_turn_look_stop_and_bad_action(room):
    sim = EmbeddedSimulator()
    sim.reset(room, Pose(2.0, 2.0, 0.0))
    assert sim.step("turn_left").pose.heading == pytest.approx(math.radians(30))
    assert sim.step("turn_right").pose.heading == pytest.approx(0.0, abs=1e-9)
    for _ in range(3):
        obs = sim.step("look_down")
    assert obs.pose.elevation == pytest.approx(-math.radians(30))  # saturates
    assert obs.depth[-10:].max() > 0  # sees the floor
    assert sim.step("stop").info["stopped"]
    with pytest.raises(PlmdError):
        sim.step("jump")


def test_noise_is_seeded(room):
    def run(seed):
        sim = EmbeddedSimulator(actuation_noise=True, pose_noise=True, seed=seed)
        sim.reset(room, Pose(1.0, 1.0, 0.5))
        for a in ["move_forward", "turn_left", "move_forward", "move_forward"]:
            obs = sim.step(a)
        return obs

    a, b, c = run(1), run(1), run(2)
    assert a.true_pose == b.true_pose and a.pose == b.pose
    assert a.true_pose != c.true_pose
    assert a.pose != a.true_pose  # odometry drifts from the truth


@pytest.fixture(scope="module")
def house():
    return generate_scene(2, max_area=90)


def test_house_frames_semantics_and_640x480(house):
    couch = next(i for i in house.instances if i.category == "couch")
    vp = couch.view_points[len(couch.view_points) // 2]
    sim = EmbeddedSimulator(SensorSpec(width=640, height=480))
    obs = sim.reset(house, vp)
    assert obs.rgb.shape == (480, 640, 3)
    assert (obs.instance == couch.id).sum() > 500
    assert (obs.semantic[obs.instance == couch.id] == house.categories.index("couch")).all()
    assert (obs.depth > 0).mean() > 0.5


def test_segmentation_noise(house):
    couch = next(i for i in house.instances if i.category == "couch")
    pose = couch.view_points[0]
    _, _, sem, inst = render(house, pose, SensorSpec())
    rng = np.random.default_rng(0)
    assert (SegmentationNoise(mode="gt").apply(sem, inst, house, rng) == sem).all()
    eroded = SegmentationNoise(miss_prob=0, confusion_prob=0, false_positives_per_frame=0, erosion_px=1).apply(sem, inst, house, rng)
    assert ((eroded >= 0).sum() < (sem >= 0).sum()) and ((eroded >= 0) <= (sem >= 0)).all()
    missed = SegmentationNoise(miss_prob=1.0, false_positives_per_frame=0).apply(sem, inst, house, rng)
    assert (missed == -1).all()
    confused = SegmentationNoise(miss_prob=0, confusion_prob=1.0, erosion_px=0, false_positives_per_frame=0).apply(sem, inst, house, rng)
    m = inst == couch.id
    assert (confused[m] != sem[m]).all()
    a = SegmentationNoise(false_positives_per_frame=3).apply(sem, inst, house, np.random.default_rng(5))
    b = SegmentationNoise(false_positives_per_frame=3).apply(sem, inst, house, np.random.default_rng(5))
    assert (a == b).all()
    with pytest.raises(PlmdError):
        SegmentationNoise(mode="rednet")


def test_goal_image_reidentifies_instance_with_keypoints(house):
    import cv2

    target = next(i for i in house.instances if i.category == "couch")
    sensor = SensorSpec(width=320, height=240)
    rgb, pose, params = render_goal_image(house, target.id, sensor, np.random.default_rng(0))
    assert rgb.shape == (240, 320, 3) and params["visible_pixels"] > 1000
    assert params["focal_px"] == pytest.approx(sensor.focal_px) and params["instance_id"] == target.id
    assert house.is_navigable(pose.x, pose.y)
    # Another view point ~0.4 m away matches the goal image better than views of other objects.
    d = np.array([np.hypot(v.x - pose.x, v.y - pose.y) for v in target.view_points])
    same, _, _, _ = render(house, target.view_points[int(np.argmin(np.abs(d - 0.4)))], sensor)
    others = [i for i in house.instances if i.category and i.id != target.id and i.view_points][:4]
    sift = cv2.SIFT_create()
    bf = cv2.BFMatcher(cv2.NORM_L2)

    def good(a, b):
        _, da = sift.detectAndCompute(cv2.cvtColor(a, cv2.COLOR_RGB2GRAY), None)
        _, db = sift.detectAndCompute(cv2.cvtColor(b, cv2.COLOR_RGB2GRAY), None)
        if da is None or db is None or len(db) < 2:
            return 0
        return sum(1 for m in bf.knnMatch(da, db, k=2) if len(m) == 2 and m[0].distance < 0.75 * m[1].distance)

    n_same = good(rgb, same)
    assert n_same >= 8
    for o in others:
        other, _, _, _ = render(house, o.view_points[0], sensor)
        assert good(rgb, other) < n_same


def test_random_walk_in_a_house_never_leaves_navigable_floor(house):
    sim = EmbeddedSimulator(SensorSpec(width=8, height=6), actuation_noise=True, seed=3)
    rng = np.random.default_rng(3)
    obs = sim.reset(house, house.sample_start(rng))
    collisions = 0
    for _ in range(400):
        action = "move_forward" if rng.random() < 0.7 else str(rng.choice(["turn_left", "turn_right"]))
        obs = sim.step(action)
        collisions += obs.collided
        assert house.is_navigable(obs.true_pose.x, obs.true_pose.y)
    assert collisions > 0  # it did run into things, and was stopped
