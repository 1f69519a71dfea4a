"""heeltoe_controller."""

__version__ = "0.1.0"
