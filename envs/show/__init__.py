"""The show room: showing motions. ``motion`` (the ``Motion`` type and its CSV reader: a leaf),
``render`` (headless pictures) < ``gui`` (a PyBullet window) < ``playback`` (videos, contact sheets,
real-time playback), and ``viewer`` (the browser viewer). Imports: the collision and robot rooms,
``scenes``, ``cellio``; never the gym room.
"""
