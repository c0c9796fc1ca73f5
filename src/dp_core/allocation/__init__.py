"""Control allocation: configurations per health mask (§3.5), the alpha law (§3.3) and the strategies.

* :mod:`.configuration`: ``B``, ``B†`` (10), rank and condition checks, the cache;
* :mod:`.slabs`: the alpha law, once, for any slab polytope;
* :mod:`.ams`: the attainable set as a zonotope, its facets, volumes and slices;
* :mod:`.strategies`: ``scaled``, ``clipped``, ``qp``; :mod:`.direct`: ``direct``;
  :mod:`.registry`: the methods by name;
* :mod:`.allocator`: the :class:`Allocator` the reference simulation and the node use.
"""

from .allocator import Allocator
from .ams import Zonotope, polytope_volume, slice_polygon
from .configuration import (
    DEFAULT_MAX_CONDITION,
    AllocatorConfiguration,
    ConfigurationCache,
    reconfigure,
    weighted_pseudo_inverse,
)
from .registry import METHODS, strategy_class
from .slabs import Slabs, scaling_factor
from .strategies import (
    Allocation,
    QPSettings,
    Strategy,
    direction_metrics,
    direction_metrics_batch,
)

__all__ = [
    "DEFAULT_MAX_CONDITION",
    "METHODS",
    "Allocation",
    "Allocator",
    "AllocatorConfiguration",
    "ConfigurationCache",
    "QPSettings",
    "Slabs",
    "Strategy",
    "Zonotope",
    "direction_metrics",
    "direction_metrics_batch",
    "polytope_volume",
    "reconfigure",
    "scaling_factor",
    "slice_polygon",
    "strategy_class",
    "weighted_pseudo_inverse",
]
