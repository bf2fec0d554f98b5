"""``python -m plant.robots.coman``: regenerate ``coman.xml`` from the reference parameters."""

from __future__ import annotations

import sys

from plant.robots.coman.model import main

sys.exit(main())
