"""The scenarios (YAML), shipped in the wheel as `saurian_drake.diagrams`."""
