"""rotorfault: physics-based synthetic vibration data for bearing and misalignment diagnosis.

The Python API (``rotorfault.api``, re-exported here; the command line only wraps it):
``generate``, ``plan``, ``simulate``, ``calibrate``, ``import_rig``, ``load_corpus``,
``train``, ``evaluate``, ``signatures``, ``export_hub``, ``bundled_configs``, ``config_path``.

Installed layout (one namespace, nothing shadows other packages):
``rotorfault.generator`` (physics, sampling, storage), ``rotorfault.datasets``
(PyTorch data layer), ``rotorfault.models`` (diagnosers), ``rotorfault.main`` (CLI).
Importing ``rotorfault`` loads none of them; each API function imports what it needs.
"""

__version__ = "0.1.0"

_API = ("bundled_configs", "calibrate", "config_path", "evaluate", "export_hub", "generate", "import_rig",
        "load_config", "load_corpus", "plan", "signatures", "simulate", "train")


def __getattr__(name):  # PEP 562: the API on first use, so that `import rotorfault` stays light
    if name in _API:
        from . import api

        return getattr(api, name)
    raise AttributeError(f"module 'rotorfault' has no attribute {name!r}")


def __dir__():
    return sorted([*globals(), *_API])


__all__ = ["__version__", "bundled_configs", "calibrate", "config_path", "evaluate", "export_hub", "generate",
           "import_rig", "load_config", "load_corpus", "plan", "signatures", "simulate", "train"]
