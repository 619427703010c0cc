"""Rig presets: geometry, shaft and housing of known test rigs (TOML)."""
