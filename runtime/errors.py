"""The base of the runtime's block errors (its own module so the write checks can subclass it)."""


class BlockError(RuntimeError):
    """Base class of block errors."""
