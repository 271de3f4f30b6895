"""The error every road reader raises (TOML and OpenDRIVE alike), in a module of its own so the
readers depend on it and not on each other."""


class RoadFileError(ValueError):
    """A road file is malformed; the message names the file, the field and the expected form."""
