"""softact: hysteresis-aware modelling and control of soft pneumatic actuators."""

__version__ = "0.1.0"
