import os

from plmd_cli.core.io import append_jsonl, atomic_write_json, read_jsonl


def test_atomic_write_leaves_no_temp_files_and_normal_permissions(tmp_path):
    path = atomic_write_json(tmp_path / "a" / "x.json", {"k": 1})
    assert path.read_text().strip() == '{\n  "k": 1\n}'
    assert [p.name for p in path.parent.iterdir()] == ["x.json"]
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask


def test_read_jsonl_ignores_a_torn_last_line(tmp_path):
    path = tmp_path / "r.jsonl"
    append_jsonl(path, {"a": 1})
    append_jsonl(path, {"a": 2})
    with open(path, "a") as f:
        f.write('{"a": 3')  # a write cut short by a kill
    assert read_jsonl(path) == [{"a": 1}, {"a": 2}]
