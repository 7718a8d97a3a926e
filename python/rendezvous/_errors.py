"""The one exception bad input raises."""


class InputError(ValueError):
    """Bad input: which file, which JSON path, what was expected.

    ``str(e)`` is the message the command line prints after ``error:``.
    """

    def __init__(self, message: str, file: str, path: str, msg: str) -> None:
        super().__init__(message)
        #: The file, ``"arguments"`` for a keyword argument, ``"set"`` for a patch.
        self.file = file
        #: Dotted JSON path of the offending field (``"."`` for the whole file).
        self.path = path
        #: What is wrong and what was expected.
        self.msg = msg
