"""House families: named generator settings whose scene ids say which recipe made a house."""

import pytest

from plmd_cli.core.errors import PlmdError
from plmd_cli.world import generate_house
from plmd_cli.world.families import family_house, parse_procedural, procedural_source


def test_the_default_family_is_generate_house_with_its_defaults():
    assert family_house("default", 5003).to_json() == generate_house(5003).to_json()


def test_large_houses_are_large_and_reproducible():
    a, b = family_house("large", 6001), family_house("large", 6001)
    assert a.to_json() == b.to_json()
    area = sum((r.rect[2] - r.rect[0]) * (r.rect[3] - r.rect[1]) for r in a.rooms)
    assert 150 * 0.8 <= area <= 400 and len(a.rooms) >= 8


def test_sources_and_scene_ids_round_trip():
    from plmd_cli.nav.scenes import resolve_scene, scene_set_id
    from plmd_cli.world.families import house_name

    assert procedural_source(6000, "large") == "procedural:large:6000" and procedural_source(5000) == "procedural:5000"
    assert parse_procedural("procedural:large:6000") == ("large", 6000) and parse_procedural("procedural:7") == ("default", 7)
    assert resolve_scene(house_name(6000, "large"), None) == "procedural:large:6000"
    assert resolve_scene("house-005000", None) == "procedural:5000"
    assert scene_set_id(scene_ids=["house-large-006000", "house-large-006001"]) == "houses:large:6000-6001"
    assert scene_set_id(scene_ids=["house-005000", "house-005001"]) == "houses:5000-5001"
    with pytest.raises(PlmdError, match="unknown"):
        procedural_source(1, "huge")


def test_scenes_generate_reaches_the_family(cli, tmp_path):
    import json

    r = cli("scenes", "generate", "--family", "large", "--count", "1", "--seed", "6001", "--out", tmp_path, "--json")
    assert r.code == 0, r.err
    (row,) = json.loads(r.out)["houses"]
    assert row["rooms"] == len(family_house("large", 6001).rooms)
    bad = cli("scenes", "generate", "--family", "huge", "--out", tmp_path / "x")
    assert bad.code == 1 and "unknown" in bad.err
