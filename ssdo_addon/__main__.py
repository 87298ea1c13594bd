"""`python -m ssdo_addon`: the command line (cli.py), once this Python is known to have what it needs."""

import sys

from .commands.requirements import exit_if_missing

exit_if_missing()            # numpy and OpenImageIO, in one line, before cli.py imports them

from .commands.cli import main

sys.exit(main())
