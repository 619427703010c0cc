"""rotorfault: physics-based synthetic vibration data for bearing and misalignment diagnosis.

Installed layout (one namespace, nothing shadows other packages):
``rotorfault.generator`` (physics, sampling, storage), ``rotorfault.datasets``
(PyTorch data layer), ``rotorfault.models`` (diagnosers), ``rotorfault.main`` (CLI).
"""

__version__ = "0.1.0"
