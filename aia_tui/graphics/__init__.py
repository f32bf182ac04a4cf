"""Camera frames as terminal graphics: half-blocks everywhere, sixel and kitty where supported.

Every encoder turns an RGB array into a ``Picture`` of a given size in cells; the camera widget
paints it. Encoding is pure and thread-safe, so it runs off the event loop.
"""

from aia_tui.graphics.picture import MODES, Picture, UnknownGraphicsError, check_mode, encode

__all__ = ["MODES", "Picture", "UnknownGraphicsError", "check_mode", "encode"]
