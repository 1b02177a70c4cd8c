"""Layout oracles: how many of evaluate's hidden goals could a model find at all?

The embedded world draws a house's rooms first and its furniture after them (world/layout.py,
world/furnish.py), so a house's furniture can be redrawn with its rooms kept. An oracle redraws
each house's furniture K times, renders every true top-down map and crops it exactly like each
pair (data.pairs.crop_like_pair); its belief about a pair's cell is the share of the K maps that
put each label there. Evaluate scores its mode (each cell's most frequent label) as it scores a
learned model's, and picks its goal as it picks theirs (the disc of most goal probability):

- `layout_oracle` knows the unseen rooms exactly (walls, doors, room types) and the placement
  rules, but not where this house's furniture went: a ceiling in practice for a model that has to
  guess the rooms too (a model beats it only by reading from the seen furniture where the unseen
  furniture went);
- `walls_oracle` draws the room types shuffled among the house's rooms in every redraw: it knows
  every unseen wall and door, but not which room is the bedroom.

experiments/probes/goal_ceiling.py adds a third (the seen rooms' types kept) and draws trials. Measured on
the 12 held-out houses (32 redraws): goal hits 0.684 and 0.306 (the shipped nets 0.164 / 0.190,
chance 0.086); the maps' obstacle IoU 0.54 and 0.36 (the shipped model's mode 0.35): furniture is
about two thirds of the blocked cells, and the walls oracle's mean map keeps little of it.
"""

from __future__ import annotations

import numpy as np

from plmd_cli.core.errors import PlmdError
from plmd_cli.data.pairs import crop_like_pair
from plmd_cli.data.store import Dataset
from plmd_cli.labelmap import CATEGORY_BASE, read_label_map

ORACLES = ("layout_oracle", "walls_oracle")


def house_seed(scene: str) -> int:
    """The generate_house seed of an embedded scene name ('house-17' -> 17)."""
    try:
        return int(str(scene).rsplit("-", 1)[1])
    except (IndexError, ValueError):
        raise PlmdError(f"scene {scene!r} is not an embedded procedural house ('house-N'); the layout "
                        "oracles redraw the furniture of those only.") from None


class HouseRedraws:
    """One house's true map and its furniture redrawn K times, as full-grid label maps."""

    def __init__(self, seed: int, palette, furnishings: int, rng_seed: int = 0):
        # world/ loads the ray-cast simulator (~0.4 s): only when an oracle runs, not with `plmd report`.
        from plmd_cli.world.layout import generate_house
        from plmd_cli.world.sources import scene_from_house

        own = scene_from_house(generate_house(seed))
        self.own, self.rooms = own.topdown_labels(palette), own.room_map + 1  # room index + 1; 0 outside
        self._bare = generate_house(seed, furnish=False)
        self._types = [room.type for room in self._bare.rooms]
        self._palette = palette
        self.redrawn, self.shuffled = [], []
        for k in range(furnishings):
            rng = np.random.default_rng([rng_seed, seed, k])
            self.redrawn.append(self.redraw(rng))
            self.shuffled.append(self.redraw(rng, range(len(self._types))))

    @property
    def room_count(self) -> int:
        return len(self._types)

    def redraw(self, rng: np.random.Generator, shuffle=()) -> np.ndarray:
        """A true map with new furniture; the rooms listed in `shuffle` swap types among themselves."""
        from plmd_cli.world.furnish import furnish_house
        from plmd_cli.world.sources import scene_from_house

        order = list(range(len(self._types)))
        if shuffle:
            for i, j in zip(shuffle, rng.permutation(list(shuffle))):
                order[i] = int(j)
        for room, i in zip(self._bare.rooms, order):
            room.type = self._types[i]
        self._bare.objects = furnish_house(self._bare, rng)
        labels = scene_from_house(self._bare).topdown_labels(self._palette)
        for room, t in zip(self._bare.rooms, self._types):
            room.type = t
        return labels


class LayoutOracle:
    """Per-pair label shares of the oracles for a dataset collected from the embedded houses. Keeps the
    redraws of the last house asked for (pairs of one house come together in a split)."""

    def __init__(self, ds: Dataset, furnishings: int = 32, seed: int = 0):
        if (ds.meta.get("config") or {}).get("scene_dir") is not None:
            raise PlmdError(f"{ds.root} was collected from scene files, not the embedded procedural houses: the "
                            "layout oracles redraw the furniture of procedural houses only.")
        if furnishings < 1:
            raise PlmdError(f"the oracles need at least one furniture redraw per house, got {furnishings}.")
        self.ds, self.furnishings, self.seed = ds, int(furnishings), int(seed)
        self._house: tuple[str, HouseRedraws] | None = None
        self._finals: dict[str, np.ndarray] = {}

    def house(self, scene: str) -> HouseRedraws:
        if self._house is None or self._house[0] != scene:
            self._house = (scene, HouseRedraws(house_seed(scene), self.ds.palette, self.furnishings, self.seed))
            self._finals.clear()
        return self._house[1]

    def final_map(self, rec: dict) -> np.ndarray:
        """The explored map at the end of the pair's episode: pairs are cropped around it."""
        unit = rec["id"].split("_t")[0]
        if unit not in self._finals:
            self._finals[unit] = read_label_map(self.ds.root / "episodes" / unit / "final.png", self.ds.palette)
        return self._finals[unit]

    def shares(self, rec: dict, truth: np.ndarray) -> dict[str, np.ndarray]:
        """{oracle: the share of its redraws holding each label (L, H, W)} on the pair's crop;
        refuses a pair whose house, redrawn by generate_house(seed), does not reproduce its stored
        true map."""
        house = self.house(rec["scene"])
        crops = crop_like_pair(self.ds, rec, [house.own, *house.redrawn, *house.shuffled], self.final_map(rec))
        if not np.array_equal(crops[0], truth):
            raise PlmdError(f"{rec['scene']}: the redrawn house does not reproduce pair {rec['id']}'s true map; the "
                            "layout oracles need houses made by generate_house(seed) with its default options.")
        k = self.furnishings
        maps = np.stack(crops[1:])
        labels = np.arange(CATEGORY_BASE + self.ds.palette.n)
        onehot = maps[:, None] == labels[None, :, None, None]  # (2K, L, H, W)
        return {"layout_oracle": onehot[:k].mean(0, dtype=np.float32),
                "walls_oracle": onehot[k:].mean(0, dtype=np.float32)}
