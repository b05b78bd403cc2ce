"""rwsteer: haptic steer-by-wire design toolkit."""

__version__ = "0.1.0"
