"""The one exception type for problems with the user's input."""


class SSDOInputError(ValueError):
    """Input the engine cannot use; the message names the pass, file or setting at fault.

    The CLI turns it into one line and exit code 2, the Blender operators into a UI report.
    Any other exception escaping the engine is a bug in this project.
    """
