"""Shipped configs: rig presets (rigs/), ready simulations (examples/), corpora."""
