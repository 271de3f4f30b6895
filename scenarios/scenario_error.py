"""The error of an invalid scenario, in a module of its own so that the modules that check a
scenario (`config`, `config_checks`) import it and not each other."""


class ScenarioError(ValueError):
    """A scenario file or override is invalid; the message names the file and the key."""
