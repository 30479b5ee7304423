"""The .wvt compressed animation: temporal coding per vertex coordinate with a guaranteed maximum vertex
error (m); the codecs in docs/compression.md, the byte layout in docs/formats.md."""

from efabric.io.wvt.container import VERSION, chunk_boundaries, is_wvt, write_wvt
from efabric.io.wvt.decoder import decode, read_header, read_wvt
from efabric.io.wvt.encoder import encode

__all__ = ["VERSION", "chunk_boundaries", "decode", "encode", "is_wvt", "read_header", "read_wvt",
           "write_wvt"]
