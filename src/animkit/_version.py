"""The version string, below every package (io writes it into files it makes; ``animkit.__version__`` shows it)."""

__version__ = "0.1.0"
