"""One exception type for bad input, so the CLI can print one line instead of a traceback."""

from __future__ import annotations

from ..errors import InitiativeError


class DataError(InitiativeError, ValueError):
    """Bad or missing input data, naming the file and the field at fault."""

    def __init__(self, path: object, field: str | None, message: str):
        self.path = str(path)
        self.field = field
        self.message = message
        where = self.path if not field else f"{self.path}: {field}"
        super().__init__(f"{where}: {message}")

    def __reduce__(self):  # picklable, so a worker process can hand it back to the sweep
        return (type(self), (self.path, self.field, self.message))
