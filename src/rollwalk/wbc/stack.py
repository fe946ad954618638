"""The task interface of the whole-body QP, the decision vector and the task registry.

Decision vector ``ξ = [q̈ (nv), λ_1 … λ_N (3 each), μ_1 … μ_N (2 each)]`` for the robot's ``N``
wheels (``RobotModel.num_wheels``): a 3-D force at each wheel's contact point and the two
moments a line contact across the tyre can carry (about the wheel heading and about the ground
normal, :class:`rollwalk.wbc.constraints.LineContact`). Point-contact patterns use only the
first ``nv + 3 N`` entries (no moment block).

Every row block of the QP — hard constraint (level 0) or task (levels ≥ 1, eq. 14) — is one
:class:`StackTask`: a name (its key in the ``WBCConfig`` level and weight maps), a row count,
and one method :meth:`StackTask.rows` that writes its rows into views of the problem's
matrices. :mod:`rollwalk.wbc.assembly` stacks them; nothing else builds QP matrices.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from rollwalk.constants import SIDES

if TYPE_CHECKING:
    from rollwalk.references import TaskReferences
    from rollwalk.wbc.configuration import Configuration


def num_variables(nv: int, num_wheels: int, moments: bool = True) -> int:
    """Size of ξ: joint accelerations, one 3-D force per wheel, and (``moments``) two moments
    per wheel."""
    return nv + (5 if moments else 3) * num_wheels


def force_slice(nv: int, wheel: int) -> slice:
    """Where the force (3,) [N] of ``wheel`` sits in ξ."""
    return slice(nv + 3 * wheel, nv + 3 * wheel + 3)


def moment_slice(nv: int, num_wheels: int, wheel: int) -> slice:
    """Where the moments (2,) [N m] of ``wheel`` sit in ξ: about its heading ĥ, about the normal."""
    start = nv + 3 * num_wheels + 2 * wheel
    return slice(start, start + 2)


def side_name(wheel: int) -> str:
    """``"left"``/``"right"`` for a biped's wheels 0/1, else the index."""
    return SIDES[wheel] if wheel < len(SIDES) else str(wheel)


class ContactPattern(NamedTuple):
    """What fixes the problem's layout: which wheels touch the ground, whether the wheels are
    locked (walking), whether the stance wheels carry line-contact moments."""

    contact: tuple[bool, ...]
    wheels_locked: bool
    line_contact: bool

    @property
    def single_support(self) -> bool:
        """Exactly one wheel in contact: the ``single_support_*`` level and weight maps apply."""
        return sum(bool(c) for c in self.contact) == 1


class StackTask:
    """One row block of the whole-body QP.

    Subclasses set ``name`` (the config key: ``wbc.levels.<name>``, ``wbc.weights.<name>``, …),
    ``size`` (rows) and implement :meth:`rows`; optionally :meth:`active` (in which contact
    patterns the rows exist) and :meth:`build` (the instances a controller makes from its robot
    and config; the default is one instance made with no arguments).

    * ``hard``: a constraint, always at level 0 (no level or weight from the config).
    * ``hard_when_unlisted``: a task that becomes a level-0 constraint when its name is not in
      the level map (else a task left out of the map is disabled).
    * ``inequality``: :meth:`rows` writes ``C`` and ``b = (upper, lower)``, two (k,) arrays
      (a pair of views, or the rows of a (2, k) array); inequalities are level-0 only.
    * ``constant``: the rows are fixed for a contact pattern (written once per pattern).
    * ``constant_matrix``: the matrix is fixed for a pattern; :meth:`rows` then gets ``A=None``
      after the first call and writes only ``b``.
    * ``wheel``: the wheel the task applies to (``None``: the whole robot).
    """

    name: str = ""
    size: int = 0
    hard: bool = False
    hard_when_unlisted: bool = False
    inequality: bool = False
    constant: bool = False
    constant_matrix: bool = False
    wheel: int | None = None

    @property
    def label(self) -> str:
        """The name in logs and diagnostics (per wheel: ``<name>_<side>``)."""
        return self.name if self.wheel is None else f"{self.name}_{side_name(self.wheel)}"

    @classmethod
    def build(cls, robot, config) -> list[StackTask]:  # noqa: ANN001
        """The instances for a robot (``RobotModel``) and a ``WBCConfig``."""
        return [cls()]

    def active(self, pattern: ContactPattern) -> bool:
        """Whether the rows exist in this contact pattern."""
        return True

    def rows(self, config, refs, A, b) -> None:  # noqa: ANN001
        """Write the rows at ``config`` (a ``Configuration``) for ``refs`` (``TaskReferences``):
        equality ``A ξ = b`` into the views ``A`` (k, n) and ``b`` (k,), or inequality
        ``lower ≤ A ξ ≤ upper`` with ``b = (upper, lower)``. ``A`` arrives zeroed the
        first time (entries a task never writes stay 0); ``A`` is ``None`` for a
        ``constant_matrix`` task once its matrix has been written."""
        raise NotImplementedError


class MotionTask(StackTask):
    """Acceleration-level task: subclasses define ``jacobian``, ``drift`` and
    ``desired_acceleration``; :meth:`rows` writes ``[J 0] ξ = ẍ_c − J̇ q̇``."""

    def jacobian(self, config: Configuration) -> np.ndarray:  # (k, nv)
        raise NotImplementedError

    def drift(self, config: Configuration) -> np.ndarray:  # (k,) J̇ q̇
        raise NotImplementedError

    def desired_acceleration(self, config: Configuration, refs: TaskReferences) -> np.ndarray:
        raise NotImplementedError

    def rows(self, config, refs, A, b) -> None:  # noqa: ANN001
        if A is not None:
            A[:, : config.nv] = self.jacobian(config)
        np.subtract(self.desired_acceleration(config, refs), self.drift(config), out=b)
