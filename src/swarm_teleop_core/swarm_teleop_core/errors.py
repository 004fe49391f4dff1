"""Errors that carry enough context to be shown to a user as one line."""

from __future__ import annotations


class SwarmTeleopError(Exception):
    """Base of every error this project reports to users."""


class ScenarioError(SwarmTeleopError):
    """A scenario file is invalid: names the file, the field and the reason, then any further
    problems (``more``: (field, reason) pairs), one per line."""

    def __init__(self, source: str, field: str, reason: str,
                 more: list[tuple[str, str]] | None = None) -> None:
        self.source = source
        self.field = field
        self.reason = reason
        self.more = list(more or [])

        def line(where: str, why: str) -> str:
            return f'{source}: {where}: {why}' if where else f'{source}: {why}'
        text = line(field, reason)
        if self.more:
            text += ''.join(f'\n  {line(w, r)}' for w, r in self.more)
            text += f'\n  ({1 + len(self.more)} problems)'
        super().__init__(text)


class DesignError(SwarmTeleopError):
    """The Theorem 1 design is infeasible: names the condition and by how much it fails."""

    def __init__(self, condition: str, reason: str) -> None:
        self.condition = condition
        self.reason = reason
        super().__init__(f'condition {condition}: {reason}')
