"""`python -m hkbproof.cli`: the same as the `hkbproof` command."""

from . import main

raise SystemExit(main())
