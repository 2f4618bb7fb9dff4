"""poroframe: plugin-based finite elements for hierarchical poromechanics of living tissue."""

__version__ = "0.1.0"
