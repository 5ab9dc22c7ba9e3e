"""``PartitionParams``: what a support-free partition is asked for, checked in one place."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import ParameterError


@dataclass(frozen=True)
class PartitionParams:
    """overhang : degrees, the smallest angle between a downward-facing surface and the build
        plate that prints without support (0 < overhang < 90; the skeleton's cone half-angle is
        90 - overhang)
    build_volume : (X, Y, Z) mm or None (no limit)
    runs : Monte Carlo runs of the skeleton decomposition; seed : their random seed
    connector : 'pin', 'snap', 'bolt:M3', ... or 'none' (``core.fabrication.connectors``)
    tolerance : a part is support-free when its support area is at most this share of its area
    compare : also run plain random runs (the learned exit probabilities against none)
    """

    overhang: float = 45.0
    build_volume: tuple[float, float, float] | None = None
    runs: int = 200
    seed: int = 0
    connector: str = "none"
    tolerance: float = 0.01
    compare: bool = True

    def __post_init__(self) -> None:
        if not (isinstance(self.overhang, (int, float)) and math.isfinite(self.overhang) and 0 < self.overhang < 90):
            raise ParameterError(f"--overhang must be an angle between 0 and 90 degrees (exclusive), got "
                                 f"{self.overhang!r}; 45 suits most FDM printers")
        if self.build_volume is not None:
            bv = tuple(float(x) for x in self.build_volume)
            if len(bv) != 3 or not all(math.isfinite(x) and x > 0 for x in bv):
                raise ParameterError(f"--build-volume needs three positive lengths X Y Z in mm, got "
                                     f"{self.build_volume!r} (e.g. --build-volume 220 220 250)")
            object.__setattr__(self, "build_volume", bv)
        if not isinstance(self.runs, int) or self.runs < 1 or self.runs > 100000:
            raise ParameterError(f"--runs must be a whole number from 1 to 100000, got {self.runs!r}")
        if not isinstance(self.seed, int) or self.seed < 0:
            raise ParameterError(f"--seed must be a whole number >= 0, got {self.seed!r}")
        if not 0 <= self.tolerance < 0.5:
            raise ParameterError(f"tolerance must be a share in [0, 0.5), got {self.tolerance!r}")
        from ..fabrication.connectors import parse_connector

        object.__setattr__(self, "connector", parse_connector(self.connector).text)
