"""`python -m hkbproof.cli`: the same as the `hkbproof` command."""

from hkbproof.cli import main

raise SystemExit(main())
