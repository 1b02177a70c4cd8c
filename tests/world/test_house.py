
import numpy as np
import pytest
from scipy import ndimage

from plmd_cli.core.errors import PlmdError
from plmd_cli.world.furnish import ROOM_RULES
from plmd_cli.world.furniture import KINDS
from plmd_cli.world.house import House
from plmd_cli.world.layout import DOOR_WIDTH_M, generate_house
from plmd_cli.world.sources import scene_from_house

GOALS = {"chair", "couch", "potted plant", "bed", "toilet", "tv"}
PALETTE_CATS = {"chair", "couch", "potted plant", "bed", "toilet", "tv", "dining-table", "oven", "sink",
                "refrigerator", "book", "clock", "vase", "cup", "bottle"}


def test_same_seed_same_json_bytes_and_different_seeds_differ():
    a, b = generate_house(7).to_json(), generate_house(7).to_json()
    assert a == b
    assert generate_house(8).to_json() != a


def test_json_round_trip(tmp_path):
    h = generate_house(3)
    p = h.save(tmp_path / "h.json")
    back = House.load(p)
    assert back.to_json() == h.to_json()
    assert len(back.objects) == len(h.objects) > 10


@pytest.mark.parametrize("seed", range(12))
def test_footprint_rooms_doors_and_objects_are_plausible(seed):
    h = generate_house(seed)
    assert 38.0 <= h.area <= 255.0
    assert h.shape in ("rect", "L", "U")
    types = [r.type for r in h.rooms]
    assert types.count("living room") == 1 and "bathroom" in types and "kitchen" in types
    assert set(types) <= set(ROOM_RULES)  # every room type the layout makes has its own rule
    for r in h.rooms:
        x0, y0, x1, y1 = r.rect
        assert min(x1 - x0, y1 - y0) >= 2.2 - 1e-6
    assert all(d.width >= 0.8 for d in h.doors) and min(d.width for d in h.doors) >= DOOR_WIDTH_M - 1e-6
    # doors form a connected graph over all rooms
    adj = {r.id: set() for r in h.rooms}
    for d in h.doors:
        adj[d.rooms[0]].add(d.rooms[1])
        adj[d.rooms[1]].add(d.rooms[0])
    seen, todo = set(), [h.rooms[0].id]
    while todo:
        k = todo.pop()
        if k not in seen:
            seen.add(k)
            todo += list(adj[k])
    assert seen == {r.id for r in h.rooms}
    for o in h.objects:
        assert o.category is None or o.category in PALETTE_CATS
        assert o.kind in KINDS and (o.width, o.depth) == pytest.approx(KINDS[o.kind].size[:2], abs=1.0)
        if o.parent is None:  # floor pieces lie inside their room and do not overlap each other
            fx0, fy0, fx1, fy1 = o.footprint()
            rx0, ry0, rx1, ry1 = next(r.rect for r in h.rooms if r.id == o.room)
            assert rx0 - 1e-6 <= fx0 and fx1 <= rx1 + 1e-6 and ry0 - 1e-6 <= fy0 and fy1 <= ry1 + 1e-6
    floor = [o for o in h.objects if o.parent is None]
    for i, a in enumerate(floor):
        for b in floor[i + 1 :]:
            ax0, ay0, ax1, ay1 = a.footprint()
            bx0, by0, bx1, by1 = b.footprint()
            overlap = min(ax1, bx1) - max(ax0, bx0) > 0.011 and min(ay1, by1) - max(ay0, by0) > 0.011
            if {a.kind, b.kind} in ({"chair", "dining_table"}, {"chair", "desk"}):
                continue  # chairs are tucked a little under their table, as in real homes
            assert not overlap, (a.kind, b.kind)
    # small objects rest on their parent's top
    byid = {o.id: o for o in h.objects}
    for o in h.objects:
        if o.parent is not None:
            p = byid[o.parent]
            assert o.z == pytest.approx(p.z + p.height, abs=1e-3)


def test_shapes_and_bad_options():
    assert generate_house(1, shape="L").shape in ("L", "rect")
    assert len(generate_house(5, shape="U", min_area=150, max_area=200).footprint) == 3
    with pytest.raises(PlmdError):
        generate_house(0, shape="star")
    with pytest.raises(PlmdError):
        generate_house(0, min_area=300, max_area=100)


@pytest.mark.parametrize("seed", [0, 4, 9])
def test_navigable_is_one_component_reaching_every_room_and_goals_have_view_points(seed):
    h = generate_house(seed)
    s = scene_from_house(h)
    _, n = ndimage.label(s.navigable)
    assert n == 1
    for k, name in enumerate(s.room_names):
        assert (s.navigable & (s.room_map == k)).sum() > 20, name
    goals = [i for i in s.instances if i.category in GOALS]
    assert len(goals) >= 5
    for ins in goals:
        assert ins.view_points, (ins.kind, ins.room)
        for vp in ins.view_points[:: max(1, len(ins.view_points) // 10)]:
            assert s.is_navigable(vp.x, vp.y)
            # within 1 m of the object's footprint (centre distance minus half-diagonal bound)
            half = 0.5 * np.hypot(ins.size[0], ins.size[1])
            assert np.hypot(vp.x - ins.center_xy[0], vp.y - ins.center_xy[1]) <= 1.0 + half + 0.05
