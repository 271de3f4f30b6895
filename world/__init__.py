"""The road world: analytic road geometry, OpenDRIVE import, MuJoCo road surface, traffic."""
