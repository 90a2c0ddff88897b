"""The one error type for bad input: it names the file, the key and the problem."""


class InputError(Exception):
    """Bad input in a scenario or campaign file (or a command-line option).

    Parameters
    ----------
    file : str
        The file at fault (or ``"command line"``).
    key : str
        Dotted path of the offending key (``""`` for the whole file).
    message : str
        What is wrong, in words a user can act on.
    """

    def __init__(self, file, key, message):
        self.file = str(file)
        self.key = key
        self.message = message
        super().__init__(self.line())

    def line(self):
        where = f"{self.file}: {self.key}" if self.key else self.file
        return f"{where}: {self.message}"
