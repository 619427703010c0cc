"""``python -m rotorfault``: same as the ``rotorfault`` console script."""

from rotorfault.main import main

raise SystemExit(main())
