"""AIA Teaching Studio engine: simulation, tasks, learning and storage (never imports textual)."""

__version__ = "0.1.0"
