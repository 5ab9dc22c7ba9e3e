"""Stage 7, output: what the stages made, as files a user opens: a coloured PLY (``ply``, colours
from ``colors``), STL and 3MF parts (``export``), a decomposition's folder (``partfiles``), a
fabrication's folder (``fabfiles``) and headless pictures (``render``). Every file is written
atomically (``core.atomic``).
"""
