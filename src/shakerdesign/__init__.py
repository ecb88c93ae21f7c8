"""shakerdesign: design the command one exciter plays so a building responds as if wind or an
earthquake acted on it (Park, thesis ch. 3)."""

__version__ = "0.1.0"
