"""The experiments layer: walks, campaigns, the report, stability analysis, plots, benches.

Imports systems, gaits and model; never cli.
"""
