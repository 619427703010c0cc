"""Where the real recordings live: one setting, ``ROTORFAULT_RIGDATA``.

Default ``../shared/rigdata`` (relative to the working directory, i.e. beside a clone).
"""

from __future__ import annotations

import os
from pathlib import Path

ENV = "ROTORFAULT_RIGDATA"
DEFAULT = "../shared/rigdata"


def rigdata_root() -> Path:
    return Path(os.environ.get(ENV, DEFAULT)).expanduser().resolve()
