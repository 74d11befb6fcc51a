"""`python -m apprentice.cli`: the `apprentice` command."""

import sys

from apprentice.cli.main import main

sys.exit(main())
