"""plmd: Plug-and-play Label Map Diffusion for goal-oriented navigation."""

__version__ = "0.1.0"
