"""rollwalk: online dynamic motion planning and whole-body control for wheeled biped robots.

Implements Xin & Vijayakumar, "Online Dynamic Motion Planning and Control for Wheeled Biped
Robots": Cart-LIPM rolling, under-actuated LIPM footstep MPC, and a prioritized whole-body
QP controller with nonholonomic wheel constraints, on MuJoCo and PyBullet.
"""

__version__ = "0.1.0"

__all__ = ["Command", "Observation", "Session", "__version__"]


def __getattr__(name: str):  # the Session on first use: `import rollwalk` (the CLI) stays fast
    if name in ("Command", "Observation", "Session"):
        from rollwalk import session

        return getattr(session, name)
    raise AttributeError(f"module 'rollwalk' has no attribute {name!r}")
