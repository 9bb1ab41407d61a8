"""The C99 firmware (``firmware/``) built for the host and driven from Python through ctypes.

``build`` compiles it with the system C compiler into a per-source-hash cache; ``codec`` wraps the C codec
with the Python codec's interface (events are ``protocol`` messages and FrameErrors); ``targets`` builds and
measures the microcontroller images (AVR, Cortex-M0+).
"""
