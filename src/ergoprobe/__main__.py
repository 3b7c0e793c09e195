"""``python -m ergoprobe`` runs the command line."""

from ergoprobe.cli import main

raise SystemExit(main())
