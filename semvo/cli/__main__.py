"""`python -m semvo.cli`: the `semvo` command."""

import sys

from semvo.cli import main

sys.exit(main())
