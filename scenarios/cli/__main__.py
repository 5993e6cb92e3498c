"""``python -m leafnbv.scenarios.cli ...`` runs the ``leafnbv`` command."""

import sys

from leafnbv.scenarios.cli.main import main

sys.exit(main())
