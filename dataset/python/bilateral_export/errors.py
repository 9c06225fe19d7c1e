"""The one error class of the exporter.

Every problem a user can cause (a missing file, a malformed schema, a bad rate, an occupied
output folder) is raised as an :class:`ExportError` whose message names the file or the
option at fault; the command line prints it as one line and exits 2, so no user error ever
ends in a traceback.
"""


class ExportError(Exception):
    """A user-facing export failure; the message names the file or option at fault."""
