"""Template models of the motion planner: Cart-LIPM (rolling, eq. 3-6), LIPM (stepping, eq. 7-8)."""

from rollwalk.models.cart_lipm import CartLIPM
from rollwalk.models.lipm import LIPM

__all__ = ["CartLIPM", "LIPM"]
