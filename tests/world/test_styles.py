"""The generator's style options (corridors, open plan, merged rooms, clutter, wall-mounted tvs)
and the families built from them: each option does what it says, every room stays reachable, and
houses made before the options existed keep their bytes."""

import hashlib
import json

import numpy as np
import pytest

from plmd_cli.core.errors import PlmdError
from plmd_cli.world import generate_house
from plmd_cli.world.families import HOUSE_FAMILIES, TRAINING_FAMILIES, family_house
from plmd_cli.world.furnish import _disconnected_rooms
from plmd_cli.world.layout import PUBLIC_ROOMS, _shared
from plmd_cli.world.placement import Placer


def _digest(house) -> str:
    return hashlib.sha256(house.to_json().encode()).hexdigest()[:16]


def test_houses_made_before_the_style_options_keep_their_bytes():
    # Digests of the JSON as generated before the style options were added: every dataset,
    # episode file and record names its houses by seed, so these must never change.
    assert _digest(family_house("default", 0)) == "e7947b6d64b72087"
    assert _digest(family_house("default", 59)) == "a641211470224386"
    assert _digest(family_house("default", 5000)) == "925a97d6319502a8"
    assert _digest(family_house("large", 6013)) == "567667e25ab867b5"


def _walls_on(house, i, j):
    """Wall length lying on the boundary rooms i and j share."""
    axis, c, lo, hi = _shared(house.rooms[i].rect, house.rooms[j].rect)
    total = 0.0
    for w in house.walls:
        on = (axis == "x" and abs(w.y0 - c) < 1e-6 and abs(w.y1 - c) < 1e-6) or (axis == "y" and abs(w.x0 - c) < 1e-6 and abs(w.x1 - c) < 1e-6)
        if on:
            a, b = sorted((w.x0, w.x1) if axis == "x" else (w.y0, w.y1))
            total += max(0.0, min(b, hi) - max(a, lo))
    return total, hi - lo


def _pairs(house):
    n = len(house.rooms)
    return [(i, j) for i in range(n) for j in range(i + 1, n) if _shared(house.rooms[i].rect, house.rooms[j].rect)]


def test_open_plan_builds_no_wall_between_public_rooms():
    opened = 0
    for seed in range(20):
        h = generate_house(seed, open_plan=1.0)
        for i, j in _pairs(h):
            if h.rooms[i].type in PUBLIC_ROOMS and h.rooms[j].type in PUBLIC_ROOMS:
                wall, length = _walls_on(h, i, j)
                if length >= 1.3:
                    assert wall <= 0.1 + 1e-6, (seed, h.rooms[i].name, h.rooms[j].name, wall)  # the corner stubs only
                    opened += 1
        # the opening is recorded as a wall-high door, so the rooms stay adjacent for every consumer
        walls_gone = sum(1 for i, j in _pairs(h) if h.rooms[i].type in PUBLIC_ROOMS and h.rooms[j].type in PUBLIC_ROOMS
                         and _walls_on(h, i, j)[1] >= 1.3)
        assert sum(d.height == pytest.approx(h.wall_height) for d in h.doors) == walls_gone
    assert opened >= 10
    plain = generate_house(3)
    assert all(d.height < 2.2 for d in plain.doors)


def test_corridors_are_narrow_hallways_between_rooms():
    widths = []
    for seed in range(20):
        h = generate_house(seed, corridors=1.0, min_area=120, max_area=250)
        for r in h.rooms:
            x0, y0, x1, y1 = r.rect
            if r.type == "hallway":
                widths.append(min(x1 - x0, y1 - y0))
        assert not _disconnected_rooms(h, h.objects, Placer(h, np.random.default_rng(0)))
    assert len(widths) >= 10 and min(widths) >= 0.9 - 1e-6 and any(w <= 2.0 for w in widths)


def test_merged_rooms_share_type_name_and_no_wall():
    merged = 0
    for seed in range(20):
        h = generate_house(seed, merge_rooms=1.0)
        for i, j in _pairs(h):
            a, b = h.rooms[i], h.rooms[j]
            wall, length = _walls_on(h, i, j)
            if a.name == b.name and wall <= 0.1 + 1e-6 and length >= 1.3:
                assert a.type == b.type
                merged += 1
    assert merged >= 5


def test_clutter_adds_unlabelled_pieces_and_wall_tvs_hang_above_furniture():
    def uncategorised(h):
        return sum(o.category is None and o.parent is None for o in h.objects)

    seeds = range(8)
    bare = sum(uncategorised(generate_house(s)) for s in seeds)
    dense = sum(uncategorised(generate_house(s, clutter=(2.0, 2.0))) for s in seeds)
    assert dense > bare * 1.3
    hung = 0
    for s in seeds:
        h = generate_house(s, wall_tv=1.0)
        by_id = {o.id: o for o in h.objects}
        for tv in (o for o in h.objects if o.kind == "tv"):
            under = by_id.get(tv.parent)
            assert under is None or tv.z >= under.z + under.height + 0.3 - 1e-6  # above, not on, the stand
            hung += tv.z >= 0.8
    assert hung >= len(seeds)


def test_every_family_keeps_every_room_reachable_and_is_reproducible():
    from plmd_cli.world.sources import scene_from_house

    for family in HOUSE_FAMILIES:
        for seed in (8000, 8001):
            h = family_house(family, seed)
            assert h.to_json() == family_house(family, seed).to_json()
            assert not _disconnected_rooms(h, h.objects, Placer(h, np.random.default_rng(0))), (family, seed)
        scene = scene_from_house(h)
        assert scene.navigable.sum() > 0
    assert "loft" in HOUSE_FAMILIES and "loft" not in TRAINING_FAMILIES


def test_bad_style_options_get_one_sentence():
    with pytest.raises(PlmdError, match="probability"):
        generate_house(0, open_plan=1.5)
    with pytest.raises(PlmdError, match="clutter"):
        generate_house(0, clutter=(2.0, 1.0))


def test_every_option_is_reachable_from_scenes_generate(cli, tmp_path):
    args = ["--corridors", "1", "--open-plan", "1", "--merge-rooms", "1", "--clutter", "1,1", "--wall-tv", "1"]
    r = cli("scenes", "generate", "--count", "1", "--seed", "4", "--out", tmp_path, *args)
    assert r.code == 0, r.err
    made = json.loads((tmp_path / "house-000004.json").read_text())
    want = generate_house(4, corridors=1.0, open_plan=1.0, merge_rooms=1.0, clutter=(1.0, 1.0), wall_tv=1.0)
    assert made == json.loads(want.to_json())
    r = cli("scenes", "generate", "--count", "1", "--out", tmp_path / "x", "--clutter", "high")
    assert r.code == 1 and "LOW,HIGH" in r.err
    r = cli("scenes", "families", "--json")
    assert r.code == 0 and {f["family"] for f in json.loads(r.out)["families"]} == set(HOUSE_FAMILIES)
