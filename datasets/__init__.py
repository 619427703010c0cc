"""PyTorch data layer over rotorfault corpora and imported rig recordings."""
