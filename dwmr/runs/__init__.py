"""Runs as data and on disk: the spec and the loop, the registries of parts, options and config
files, round-off ensembles, run directories (and the transactional folders under them) and sweeps."""
