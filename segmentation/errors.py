"""The one exception of this package: bad input (a file or folder and what is wrong with it)."""


class SegmentationError(Exception):
    """A problem with the user's input, as one line naming the file and the problem."""
