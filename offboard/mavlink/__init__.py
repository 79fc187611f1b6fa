"""MAVLink link layer: URLs, asyncio transports and pymavlink's sans-IO codec.

Shared by the daemon, the mock vehicle and the replayer. pymavlink's generated dialect only encodes
and decodes bytes (``parse_buffer``, ``pack``); asyncio owns every socket.
"""
