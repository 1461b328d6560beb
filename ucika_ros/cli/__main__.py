"""``python -m ucika_ros.cli``: the same as the ``ucika`` command."""

import sys

from ucika_ros.cli.main import main

sys.exit(main())
