"""baltazar-drake: object affordances and affordance-based imitation on a simulated Baltazar humanoid.

Layers: `affordances`, `imitation`, `perception` are algorithms (no pydrake); `systems` wraps
them as Drake LeafSystems; `cli` and `experiments` assemble the application.
"""

__version__ = "0.1.0"
