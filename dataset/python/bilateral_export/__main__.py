"""``python -m bilateral_export``: the command line (see cli.py)."""

from .cli import main

raise SystemExit(main())
