"""The robots' descriptions (URDF), shipped in the wheel as `saurian_drake.urdf`."""
