"""The FMI layer's build error."""


class BuildError(RuntimeError):
    """An FMU that could not be built (no compiler, a slave without a slave class, a failed compile, no shared
    libpython to bundle)."""
