"""The PLMD plug-in's choices and defaults, in a module that imports nothing (the CLI and the
report read them without pulling in the mapper)."""

GOAL_RULES = ("frontier", "blend", "candidate")  # how the belief steers (AssistConfig.goal)
BELIEFS = ("first-step", "chain")  # where the belief comes from (AssistConfig.belief)
DEFAULT_GOAL = "candidate"
DEFAULT_BELIEF = "chain"
