"""The strategy registry: `plmd navigate --strategy NAME` picks one; each says what it is and is not.

A strategy only chooses long-term goals (plmd_cli.nav.strategies.base); the Robot walks there
with the shared GoalFollower, and the PLMD assist can wrap any of them.
"""

from __future__ import annotations

from plmd_cli.core.errors import PlmdError
from plmd_cli.nav.strategies.fbe import FbeStrategy
from plmd_cli.nav.strategies.iin import IinStrategy
from plmd_cli.nav.strategies.mcoconav import McoConavStrategy
from plmd_cli.nav.strategies.oracle import OracleMapStrategy
from plmd_cli.nav.strategies.prior import PriorStrategy

STRATEGIES = {cls.name: cls for cls in (FbeStrategy, PriorStrategy, McoConavStrategy, IinStrategy, OracleMapStrategy)}


def check_strategy(name: str, task: str) -> type:
    cls = STRATEGIES.get(name)
    if cls is None:
        raise PlmdError(f"--strategy {name!r} is unknown; choose one of {', '.join(STRATEGIES)} (see `plmd navigate --list`).")
    if task not in cls.tasks:
        raise PlmdError(f"--strategy {name} is for {'/'.join(t.upper() for t in cls.tasks)}, not {task.upper()}; "
                        f"use --task {cls.tasks[0]} or another strategy.")
    return cls


def make_strategy(name: str, robot, team):
    return STRATEGIES[name](robot, team)


def describe() -> list[dict]:
    return [{"name": c.name, "tasks": list(c.tasks), "summary": c.summary, "limits": c.limits} for c in STRATEGIES.values()]
