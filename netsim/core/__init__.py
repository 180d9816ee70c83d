"""Foundations: errors, random streams, registries, the schema base, files and ownership, the frame's
timeline and the run-directory contract (results). Imports nothing else of netsim."""
