import os
import sys

from .run import main

code = main()
# bpy 4.5's module can hang in its own exit handlers (a delayed-close thread at shutdown);
# everything is written and flushed by now, so leave without running them.
sys.stdout.flush()
sys.stderr.flush()
os._exit(code)
