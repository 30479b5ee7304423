"""efabric: physically based virtual textiles and garments."""

__version__ = "0.1.0"
