"""Shared test setup.

Slow verification cases (``@pytest.mark.slow``) run in a reduced form by default, which is what
CI runs; ``CAVITYROM_FULL=1 python -m pytest`` runs them at full size.
"""

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import matplotlib  # noqa: E402

matplotlib.use("Agg")

if os.environ.get("CAVITYROM_FULL") == "1":
    os.environ.pop("CAVITYROM_REDUCED", None)
else:
    os.environ.setdefault("CAVITYROM_REDUCED", "1")
