"""The PLMD plug-in's choices and defaults, in a module that imports nothing (the CLI and the
report read them without pulling in the mapper).

Two sets of defaults: the paper's plug-in (a goal candidate from the full chain, Diffuse@[100,
50]), which the paper's tables (`plmd report main | ablations | frequency ...`) show, and the
product's (`plmd navigate --plmd`): the goal mass behind each frontier, from the first reverse
step's belief, every 25 steps, which measured better on the large episode set (`plmd report gain`).
"""

GOAL_RULES = ("frontier", "blend", "candidate")  # how the belief steers (AssistConfig.goal)
# where the belief comes from (AssistConfig.belief); "uniform" is the control: every unknown cell
# near the mapped part equally likely, no model, so a gain it shares is the rule's, not the model's
BELIEFS = ("first-step", "chain", "uniform")

PAPER_GOAL, PAPER_BELIEF = "candidate", "chain"
DEFAULT_GOAL, DEFAULT_BELIEF = "frontier", "first-step"


def default_diffuse(belief: str) -> tuple[int, int]:
    """Diffuse@[start, every] when none is given: a first-step belief costs about one planner step,
    so it is read from step 25 on, every 25 steps; a chain keeps the paper's [100, 50]."""
    return (100, 50) if belief == "chain" else (25, 25)
