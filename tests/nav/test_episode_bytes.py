"""Episode files keep their bytes: runs are paired in reports by their episode file's sha256, and
the README's records name files that are regenerated, not committed (the small set)."""

import hashlib

from plmd_cli.nav.generate import episode_set


def test_the_small_set_regenerates_byte_for_byte(cli, tmp_path):
    # The first two ObjectNav episodes of the small set (seed 1), as every record of results/nav was
    # made; a setting added later must not enter the file at its default (nav.generate.LATE_FIELDS).
    r = cli("navigate", "--task", "on", "--num-episodes", "2", "--seed", "1", "--episodes-only", "--out", tmp_path)
    assert r.code == 0, r.err
    digest = hashlib.sha256((tmp_path / "episodes.json.gz").read_bytes()).hexdigest()
    assert digest == "06d5f0bf0c7348f6462cf0800431fac4f49e3114f76483e471bb6cee587afa7b"


def test_late_settings_are_recorded_only_when_set():
    assert "family" not in episode_set("small", task="on").to_dict()
    large = episode_set("large", task="on").to_dict()
    assert large["family"] == "large" and large["exclude_start_room"] is True
