"""core.config.changed_settings: what a refused resume (collect, evaluate, navigate) names."""

from plmd_cli.core.config import changed_settings


def test_names_each_changed_setting_by_its_dotted_path():
    old = {"config": {"seed": 1, "nav": {"steps": 500}}, "machine": "a"}
    new = {"config": {"seed": 4, "nav": {"steps": 500}, "noise": "per-pair"}, "machine": "b"}
    assert changed_settings(old, new, ignore=("machine",)) == (
        "config.seed: 1 there, 4 here; config.noise: missing there, 'per-pair' here")
    assert "machine" in changed_settings(old, new)


def test_a_record_read_back_from_json_equals_the_settings_that_wrote_it():
    assert changed_settings({"diffuse": [100, 50]}, {"diffuse": (100, 50)}) == ""


def test_long_values_and_many_changes_are_cut_short():
    old = {f"k{i}": i for i in range(5)} | {"sha": "0" * 64}
    new = {f"k{i}": i + 1 for i in range(5)} | {"sha": "1" * 64}
    text = changed_settings(old, new, limit=2)
    assert text == "k0: 0 there, 1 here; k1: 1 there, 2 here; and 4 more"
    assert len(changed_settings({"sha": "0" * 64}, {"sha": "1" * 64})) < 100


def test_a_setting_added_later_resumes_at_its_legacy_value_only():
    legacy = {"config.plmd.goal": "candidate"}
    old = {"config": {"plmd": {"checkpoint": "c"}}}  # written before `goal` existed
    assert changed_settings(old, {"config": {"plmd": {"checkpoint": "c", "goal": "candidate"}}}, legacy=legacy) == ""
    assert "config.plmd.goal: 'candidate' there, 'frontier' here" in changed_settings(
        old, {"config": {"plmd": {"checkpoint": "c", "goal": "frontier"}}}, legacy=legacy)
    # a record with no plug-in block at all does not gain one
    assert "config.plmd" in changed_settings({"config": {"plmd": None}}, {"config": {"plmd": {"goal": "candidate"}}}, legacy=legacy)
