"""Version of the cobot_design package."""

__version__ = "0.1.0"
