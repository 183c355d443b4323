"""The exception raised for a file that is not a readable dem run file."""


class DemFileError(ValueError):
    """A file that cannot be read as a dem run file; the message names the file.

    `path` is the file, `reason` what was wrong with it. A missing file raises
    FileNotFoundError instead (also naming the file), as open() would.
    """

    def __init__(self, path, reason):
        super().__init__(f"{path}: {reason}")
        self.path = str(path)
        self.reason = reason
