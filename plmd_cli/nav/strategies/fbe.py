"""`fbe`: frontier-based exploration, then the goal once its category is mapped."""

from __future__ import annotations

from plmd_cli.nav.strategies.base import FrontierStrategy


class FbeStrategy(FrontierStrategy):
    name = "fbe"
    summary = ("Nearest frontier (Yamauchi 1997; the explorer of `plmd collect`), re-chosen when reached, "
               "seen or blocked; heads for the goal once its category is on the robot's map.")
    limits = "No semantic prior and no learning: it does not guess where a goal might be."
