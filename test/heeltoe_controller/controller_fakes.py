"""Stand-ins shared by the controller's in-process tests (imported as a module: pytest puts this
folder on sys.path)."""

from __future__ import annotations


class Log:
    """A logger that keeps every (severity, message) line, for the node cores that take one."""

    def __init__(self) -> None:
        self.lines: list[tuple[str, str]] = []

    def info(self, message: str) -> None:
        self.lines.append(("info", message))

    def warning(self, message: str) -> None:
        self.lines.append(("warning", message))

    def error(self, message: str) -> None:
        self.lines.append(("error", message))
