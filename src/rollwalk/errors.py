"""Exceptions with messages meant for users (the CLI prints them on one line, exit code 2)."""

from __future__ import annotations


class RollwalkError(Exception):
    """Base class of every error rollwalk raises on purpose."""


class ConfigError(RollwalkError, ValueError):
    """A configuration value, override or file is malformed or out of range."""


class ScenarioError(RollwalkError, KeyError):
    """An unknown scenario name."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class InfeasibleProblemError(RollwalkError, RuntimeError):
    """A QP has no solution; carries the problem so that it can be replayed."""

    def __init__(self, message: str, problem: object | None = None) -> None:
        super().__init__(message)
        self.problem = problem


class DependencyError(RollwalkError, ImportError):
    """An optional dependency is missing; the message says what to install."""
