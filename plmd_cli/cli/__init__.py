"""The `plmd` command line: a thin layer over the importable modules. Nothing imports this."""
