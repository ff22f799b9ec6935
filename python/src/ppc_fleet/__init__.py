"""Python access to a PPC fleet: recorded runs, the wire codec, and a live-fleet client.

- ``ppc_fleet.codec``: the postcard wire codec of every message type, encodings checked.
- ``ppc_fleet.recording``: ``read_run(path)``, a recorded run as per-robot DataFrames.
- ``ppc_fleet.analysis``: ``figures(run)``, the per-robot figures of ``coordinator analyze``.
- ``ppc_fleet.fleet``: ``Fleet``, a Zenoh client of a running fleet.
- ``ppc_fleet.plot``: the field's figures (e/rho against +-1, u against +-u_bar).
"""

__version__ = "0.1.0"

from .codec import MAX_PAYLOAD, decode, decode_as, encode, encoding_of  # noqa: E402
from .errors import DecodeError, Malformed, TooLarge, WrongEncoding  # noqa: E402
from .fleet import Fleet, FleetError, NoAnswer, Tls  # noqa: E402
from .recording import read_run  # noqa: E402
