"""Physics as CasADi expressions, one part per module: belt, sidewall, tread, road; ``tyre`` ties them."""

from .road import Road
from .tyre import InflatedState, TyreModel

__all__ = ["Road", "TyreModel", "InflatedState"]
