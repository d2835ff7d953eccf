"""``python -m orchestrator.cli``: the same as the ``cranesim`` command."""

import sys

from orchestrator.cli.main import entry

sys.exit(entry())
