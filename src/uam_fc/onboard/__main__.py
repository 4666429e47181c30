"""``python -m uam_fc.onboard``: the ``uam-fc`` command line (:func:`uam_fc.onboard.cli.main`)."""

import sys

from .cli import main

sys.exit(main())
