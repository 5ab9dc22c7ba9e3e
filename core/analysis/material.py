"""Linear-elastic materials for the stability analysis (MPa, g/cm^3)."""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import ParameterError


@dataclass(frozen=True)
class Material:
    """An isotropic linear-elastic material. modulus : Young's modulus, MPa; poisson : Poisson's
    ratio; density : g/cm^3; source : where the figures come from."""

    name: str
    modulus: float
    poisson: float
    density: float
    source: str

    def __post_init__(self) -> None:
        if not self.modulus > 0:
            raise ParameterError(f"material {self.name}: Young's modulus must be > 0 MPa, got {self.modulus}")
        if not -1.0 < self.poisson < 0.5:
            raise ParameterError(f"material {self.name}: Poisson's ratio must be in (-1, 0.5), got {self.poisson}")


#: MJF PA12 (HP 3D High Reusability PA 12, HP's technical data sheet: tensile modulus 1700 MPa
#: in XY, 1800 MPa in Z by ISO 527; density of parts 1.01 g/cm^3). The sheet gives no Poisson's
#: ratio; 0.4 is the usual figure for polyamide 12 (material databases give 0.39-0.41). The lower
#: (XY) modulus is used: the parts' print orientation is not known here.
PA12 = Material("PA12", modulus=1700.0, poisson=0.4, density=1.01,
                source="HP 3D High Reusability PA 12 data sheet (ISO 527, XY); Poisson's ratio 0.4 (typical PA12)")

#: The materials ``--material`` names.
MATERIALS: dict[str, Material] = {"pa12": PA12}


def material_named(name: str) -> Material:
    """The material ``name`` (case-insensitive); ParameterError listing the choices otherwise."""
    try:
        return MATERIALS[name.lower()]
    except KeyError:
        raise ParameterError(f"--material must be one of {', '.join(MATERIALS)}, got {name!r}") from None
