import json

from plmd_cli.labelmap import load_palette, read_label_map
from plmd_cli.world import load_scene


class _Result:
    def __init__(self, returncode, stdout, stderr):
        self.returncode, self.stdout, self.stderr = returncode, stdout, stderr


def _plmd(*args):
    """Run the CLI in-process (fast); the subprocess path is covered in test_sources."""
    import contextlib
    import io

    from plmd_cli.cli.app import main

    out, err = io.StringIO(), io.StringIO()
    code = 0
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            main([str(a) for a in args])
        except SystemExit as e:
            code = int(e.code or 0)
    return _Result(code, out.getvalue(), err.getvalue())


def test_generate_is_deterministic_resumable_and_show_draws_the_true_map(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    p = _plmd("scenes", "generate", "--count", "2", "--seed", "5", "--max-area", "70", "--out", a, "--json")
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["written"] == 2
    assert sorted(x.name for x in a.iterdir() if not x.name.startswith(".")) == ["house-000005.json", "house-000006.json"]
    assert _plmd("scenes", "generate", "--count", "2", "--seed", "5", "--max-area", "70", "--out", b).returncode == 0
    for name in ("house-000005.json", "house-000006.json"):
        assert (a / name).read_bytes() == (b / name).read_bytes()
    again = _plmd("scenes", "generate", "--count", "2", "--seed", "5", "--max-area", "70", "--out", a, "--json")
    assert json.loads(again.stdout)["kept"] == 2
    out = tmp_path / "td.png"
    p = _plmd("scenes", "show", a / "house-000005.json", "--out", out, "--json")
    assert p.returncode == 0, p.stderr
    pal = load_palette("plmd")
    drawn = read_label_map(out, pal)
    assert (drawn == load_scene(a / "house-000005.json").topdown_labels(pal)).all()
    p = _plmd("scenes", "show", a / "house-000005.json", "--out", tmp_path / "rooms.png", "--rooms")
    assert p.returncode == 0 and (tmp_path / "rooms.png").stat().st_size > 1000


def test_generate_bad_options_exit_1(tmp_path):
    p = _plmd("scenes", "generate", "--count", "1", "--shape", "star", "--out", tmp_path / "x")
    assert p.returncode == 1 and "Traceback" not in p.stderr and "shape" in p.stderr
