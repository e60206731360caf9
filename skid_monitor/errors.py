"""Errors a user can cause; the command line and the node print them as one line."""


class UserError(Exception):
    """A mistake in the user's input (file, parameter, option): reported as one line, no traceback."""


class ParameterError(UserError, ValueError):
    """A parameter value that is refused, with the reason in the message."""
