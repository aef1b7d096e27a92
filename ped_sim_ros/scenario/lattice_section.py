"""The ``lattice:`` section of a ``model: active_walker`` scenario ([HMS94] Fig. 5):
the fields of ``core.lattice_params.LatticeParams``, read with the scenario's seed as the
default seed. Errors are one-line ValueErrors naming the field (``lattice.D: ...``);
the scenario loader and the limits wrap them with the file's name."""
from __future__ import annotations

from ped_sim_ros.core.lattice_params import LatticeParams


def lattice_params(section, default_seed: int | None = None, seed: int | None = None,
                   steps: int | None = None) -> LatticeParams:
    """LatticeParams from a ``lattice:`` mapping (None: every default). The section's
    ``seed`` wins over ``default_seed`` (the scenario's); ``seed``/``steps`` arguments
    override both."""
    if section is None:
        section = {}
    if not isinstance(section, dict):
        raise ValueError(f"lattice: expected a mapping of LatticeParams fields, got "
                         f"{section!r}")
    lat = dict(section)
    if "seed" not in lat and default_seed is not None:
        lat["seed"] = default_seed
    if seed is not None:
        lat["seed"] = seed
    if steps is not None:
        lat["steps"] = steps
    try:
        return LatticeParams.from_dict(lat)
    except (ValueError, TypeError) as exc:
        msg = str(exc)
        if msg.startswith("unknown parameter"):
            raise ValueError(f"lattice: {msg}") from None
        raise ValueError(f"lattice.{msg}") from None
