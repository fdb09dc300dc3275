"""initiative: build and evaluate proactive household robots in a closed loop."""

__version__ = "0.1.0"
