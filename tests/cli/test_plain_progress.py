"""Plain progress lines (no terminal): a resumed run's ETA counts only the work done in this run."""

import re

from plmd_cli.cli import output


def test_eta_ignores_the_resumed_jump(monkeypatch, capsys):
    clock = {"t": 100.0}
    monkeypatch.setattr(output.time, "monotonic", lambda: clock["t"])
    monkeypatch.setattr(output, "PLAIN_EVERY_S", 0.0)
    with output._plain_progress("training", 1000) as advance:
        clock["t"] += 30.0
        advance(0, status="decoding pairs into the dataset cache")  # no step yet
        advance(500)  # resumed at 500 of 1000
        for _ in range(10):  # then 10 steps of 1 s each: 490 s to go, not ~10 s
            clock["t"] += 1.0
            advance(1)
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert re.search(r"510/1000 \| 51%, 0:00:40 elapsed, eta 0:08:10", last), last
