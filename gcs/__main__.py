"""`python -m gcs` is the same as the `uavgcs` console script."""

from gcs.cli import main

raise SystemExit(main())
