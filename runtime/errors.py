"""The runtime's block errors (their own module so the write checks can subclass the base)."""


class BlockError(RuntimeError):
    """Base class of block errors."""


class BlockExists(BlockError):
    """``create`` found the segment already there (another run with this id, or a killed one)."""


class BlockMissing(BlockError):
    """The segment does not exist (the supervisor has not created it, or the run is gone)."""


class BlockMismatch(BlockError):
    """The segment exists but was made from another declaration (magic, version, hash or size)."""


class WriterConflict(BlockError):
    """Another live process already writes this block (one writer per block)."""
