"""Physical constants and units shared by the aircraft model, the plants and the loop (ch. 7)."""

__all__ = ["GRAVITY"]

#: Standard gravity g (m s^-2), the g of the coordinated turn (7.6)-(7.7).
GRAVITY = 9.80665
