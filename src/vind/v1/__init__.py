"""Generated protobuf code of the ``vind.v1`` messages (do not edit; ``make proto``).

The Python package path mirrors the proto package so that the generated imports
(``from vind.v1 import header_pb2``) resolve. Use :mod:`vind.msg` instead of these modules:
it is the one place where numpy meets protobuf and where values are validated.
"""
