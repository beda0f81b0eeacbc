"""The error every point-file reader raises for a file it cannot read."""

__all__ = ["PointCloudFileError"]


class PointCloudFileError(ValueError):
    """A point-cloud file is corrupt, truncated or not in the expected format.

    A subclass of ``ValueError``; the message starts with the file name, which
    is also available as :attr:`filename`.

    Parameters
    ----------
    filename : str or path-like
        The offending file.
    problem : str
        What is wrong with it.
    """

    def __init__(self, filename, problem):
        self.filename = str(filename)
        self.problem = str(problem)
        super().__init__(f"{self.filename}: {self.problem}")

    def __reduce__(self):  # picklable across joblib workers
        return (type(self), (self.filename, self.problem))
