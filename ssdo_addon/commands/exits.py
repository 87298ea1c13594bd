"""How every command ends: one exit code and at most one line for each way it can end, the same
for `python -m ssdo_addon`, `python -m ssdo_blender` and each run of the render command. 0 done,
2 the user's input (said in one line), 130 interrupted (Ctrl-C, or a farm's kill turned into
it), 1 a bug in this project (its trace, and a line asking for the report)."""

from __future__ import annotations

import signal
import sys
import traceback

from ..errors import SSDOInputError

EXIT_OK, EXIT_FAILED, EXIT_INPUT_ERROR, EXIT_INTERRUPTED = 0, 1, 2, 130
INTERRUPTED = "interrupted; no partial file was left"


def _stderr(line: str) -> None:
    print(line, file=sys.stderr)


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def terminate_as_interrupt() -> None:
    """A farm's kill (SIGTERM) cleans up as Ctrl-C does: every staged file goes, workers stop."""
    signal.signal(signal.SIGTERM, _interrupt)


def exit_code(work, log=_stderr, interrupted: str = INTERRUPTED) -> int:
    """Run work() (which returns an exit code, or None for done) and say how it ended."""
    try:
        code = work()
        return EXIT_OK if code is None else code
    except SSDOInputError as error:
        log(f"ssdo: error: {error}")
        return EXIT_INPUT_ERROR
    except KeyboardInterrupt:
        log(f"ssdo: {interrupted}")
        return EXIT_INTERRUPTED
    except Exception as error:     # a bug in this project: its trace for the report; a farm task still ends
        traceback.print_exc()
        log(f"ssdo: error: internal error ({type(error).__name__}: {error}); please report it")
        return EXIT_FAILED
