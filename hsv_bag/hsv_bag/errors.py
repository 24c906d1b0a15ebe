"""The one exception the bag library raises for bad bags, paths and inputs."""


class BagError(Exception):
    """A bag cannot be written or read; the message is one line, meant for the user."""
