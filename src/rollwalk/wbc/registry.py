"""Which tasks a controller's stack holds: the built-in ones (:data:`rollwalk.wbc.tasks.BUILTIN_TASKS`)
and the classes registered from outside the package with :func:`register_task`.

Above the task modules (it lists them) and below the config and the controller (they ask it
which names exist and what the stack is); :mod:`rollwalk.wbc.stack` stays the interface alone.
"""

from __future__ import annotations

from rollwalk.wbc.stack import StackTask
from rollwalk.wbc.tasks import BUILTIN_TASKS, PER_WHEEL_BLOCK, TASK_NAMES

_REGISTRY: dict[str, type[StackTask]] = {}


def register_task(cls: type[StackTask]) -> type[StackTask]:
    """Make a task class from outside :mod:`rollwalk.wbc` known by its ``name``: a controller
    whose ``WBCConfig`` levels name it builds it (``cls.build(robot, config)``) into its stack.
    Usable as a class decorator; returns ``cls``."""
    if not (isinstance(cls, type) and issubclass(cls, StackTask) and cls.name):
        raise TypeError("register_task needs a StackTask subclass with a name")
    if any(cls.name == builtin.name for builtin in BUILTIN_TASKS):
        raise ValueError(f"{cls.name!r} is a built-in WBC task")
    _REGISTRY[cls.name] = cls
    return cls


def unregister_task(name: str) -> None:
    """Forget the registered task class called ``name`` (no error if there is none)."""
    _REGISTRY.pop(name, None)


def registered_tasks() -> dict[str, type[StackTask]]:
    """The task classes registered with :func:`register_task`, by name."""
    return dict(_REGISTRY)


def build_stack(robot, config) -> list[StackTask]:  # noqa: ANN001
    """The controller's stack: the built-in constraints and tasks (:data:`BUILTIN_TASKS` order,
    which is the rows' order inside each level), then the registered tasks the config's levels
    name. Per-wheel classes give one instance per wheel, interleaved wheel by wheel."""
    built = {cls: cls.build(robot, config) for cls in BUILTIN_TASKS}
    stack: list[StackTask] = []
    for cls in BUILTIN_TASKS:
        if cls in PER_WHEEL_BLOCK:
            if cls is PER_WHEEL_BLOCK[0]:  # the block: wheel by wheel, its classes in order
                for wheel in range(robot.num_wheels):
                    stack += [task for c in PER_WHEEL_BLOCK for task in built[c] if task.wheel == wheel]
            continue
        stack += built[cls]
    named = set(config.levels) | set(config.single_support_levels)
    for name, cls in _REGISTRY.items():
        if name in named:
            stack += cls.build(robot, config)
    return stack


def known_task_names() -> tuple[str, ...]:
    """Config keys a level or weight map may use: the built-in tasks' and the registered ones'."""
    return TASK_NAMES + tuple(name for name in _REGISTRY if name not in TASK_NAMES)
