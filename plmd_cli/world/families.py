"""House families: named generator settings, so a scene id says which recipe made a house.

A procedural house is (family, seed): `house-005000` is the default family's seed 5000 (the
houses the shipped model trains on come from it), `house-large-006000` the large family's seed
6000. The default family is `generate_house(seed)` with its defaults, so every existing id, dataset
and episode file keeps its house.
"""

from __future__ import annotations

from plmd_cli.core.errors import PlmdError

DEFAULT_FAMILY = "default"
HOUSE_FAMILIES: dict[str, dict] = {
    DEFAULT_FAMILY: {},  # 40-250 m2, 2-10 rooms
    # Navigation's large episode set: 150-400 m2 with 8-16 rooms, where a plain explorer no longer
    # finds most goals within 500 steps. The shipped model never trained on this family.
    "large": {"min_area": 150.0, "max_area": 400.0, "max_rooms": 16},
    # Closer to real floors (issue 31): the default's size range with corridors, open-plan living /
    # kitchen / dining, merged (L- and T-shaped) rooms, clutter from none to dense, wall-mounted tvs.
    "varied": {"corridors": 0.3, "open_plan": 0.5, "merge_rooms": 0.25, "clutter": (0.0, 1.5), "wall_tv": 0.4},
    # Apartments: 30-80 m2, few rooms, mostly open plan.
    "apartment": {"min_area": 30.0, "max_area": 80.0, "max_rooms": 6, "corridors": 0.4, "open_plan": 0.8,
                  "merge_rooms": 0.2, "clutter": (0.3, 1.5), "wall_tv": 0.5},
    # Held out of every training set, to measure transfer: a style beyond the training families'
    # ranges (every public wall open, half the annex rooms merged, denser clutter than any of them).
    "loft": {"min_area": 60.0, "max_area": 160.0, "max_rooms": 8, "corridors": 0.6, "open_plan": 1.0,
             "merge_rooms": 0.5, "clutter": (1.5, 2.5), "wall_tv": 0.8},
}
# The families a model may train on; `loft` is for measuring only.
TRAINING_FAMILIES = ("default", "large", "varied", "apartment")


def family_options(family: str) -> dict:
    if family not in HOUSE_FAMILIES:
        raise PlmdError(f"house family {family!r} is unknown; use one of {', '.join(HOUSE_FAMILIES)}.")
    return dict(HOUSE_FAMILIES[family])


def family_house(family: str, seed: int, **extra):
    from plmd_cli.world.layout import generate_house

    return generate_house(int(seed), **family_options(family), **extra)


def house_name(seed: int, family: str = DEFAULT_FAMILY) -> str:
    """The scene id of a procedural house: house-005000, house-large-006000."""
    return f"house-{seed:06d}" if family == DEFAULT_FAMILY else f"house-{family}-{seed:06d}"


def procedural_source(seed: int, family: str = DEFAULT_FAMILY) -> str:
    """The source string load_ref reads: procedural:SEED, or procedural:FAMILY:SEED."""
    family_options(family)
    return f"procedural:{seed}" if family == DEFAULT_FAMILY else f"procedural:{family}:{seed}"


def parse_procedural(source: str) -> tuple[str, int]:
    """(family, seed) of a procedural:... source."""
    parts = source.split(":")
    try:
        if len(parts) == 2:
            return DEFAULT_FAMILY, int(parts[1])
        if len(parts) == 3:
            family_options(parts[1])
            return parts[1], int(parts[2])
    except ValueError:
        pass
    raise PlmdError(f"{source!r} is not a procedural house source; use procedural:SEED or procedural:FAMILY:SEED.")
