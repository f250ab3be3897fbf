"""The campaigns (YAML), shipped in the wheel as `saurian_drake.diagrams.campaigns`."""
