"""Errors that carry enough context to be shown to a user as one line."""

from __future__ import annotations


class SwarmTeleopError(Exception):
    """Base of every error this project reports to users."""


class ScenarioError(SwarmTeleopError):
    """A scenario file is invalid: names the file, the field and the reason."""

    def __init__(self, source: str, field: str, reason: str) -> None:
        self.source = source
        self.field = field
        self.reason = reason
        where = f'{source}: {field}' if field else source
        super().__init__(f'{where}: {reason}')


class DesignError(SwarmTeleopError):
    """The Theorem 1 design is infeasible: names the condition and by how much it fails."""

    def __init__(self, condition: str, reason: str) -> None:
        self.condition = condition
        self.reason = reason
        super().__init__(f'condition {condition}: {reason}')
