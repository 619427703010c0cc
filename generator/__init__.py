"""Physics, sampling and storage of synthetic vibration records."""
