"""Ready single-record simulation configs on the cwru_6205 rig."""
