"""Navigation: ObjectNav, Instance-ImageNav and Multi-Robot ObjectNav on any Simulator, with
strategies (a registry), the PLMD plug-in and a resumable episode runner.

    from plmd_cli.nav.config import NavConfig, AssistConfig
    from plmd_cli.nav.episodes import load_episodes
    from plmd_cli.nav.episode import run_episode
    record = run_episode(load_episodes("episodes.json.gz")[0], NavConfig(strategy="prior"),
                         AssistConfig(checkpoint="checkpoints/plmd-deep-h420"))

Modules: config (settings), episodes (habitat-format files), generate (held-out episodes),
scenes (scene_id -> scene), goals (goal instances, view points, goal images), metrics,
robot (one agent's decision loop), strategies/ (fbe, prior, mcoconav, iin, oracle-map),
cooccurrence (the offline scorer), matching (IIN image matching), assist (PLMD, the only module
that loads torch, lazily), episode (one episode), runner (a run folder), video (pictures).
"""
