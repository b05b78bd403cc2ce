"""``python -m rwsteer.cli``: the same as the ``rwsteer`` command."""

import sys

from rwsteer.cli import main

sys.exit(main())
