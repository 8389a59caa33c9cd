"""Name -> how to make it: the generated assets (`parametric.ASSETS`), plus user meshes added at run time."""

from __future__ import annotations

from typing import Any

from .errors import UnknownAssetError
from .parametric import ASSETS
from .spec import AssetSpec


def resolve(name: str, params: Any = None, cache_dir: Any = None) -> tuple[AssetSpec, Any]:
    """(spec, params) of a generated asset (default params unless given) or of a user mesh
    registered with ``add_user_asset`` (its recorded params unless given).

    Raises:
        UnknownAssetError: no such asset.
        AssetParameterError: ``params`` is not of the asset's parameter class.
    """
    from .errors import AssetParameterError

    if name in ASSETS:
        spec = ASSETS[name]
    else:
        from .user_mesh import user_spec

        found = user_spec(name, cache_dir)
        if found is None:
            raise UnknownAssetError(f"unknown asset {name!r}; known: {', '.join(ASSETS)} "
                                    "(and user meshes added with `tacsim assets add`)")
        spec, recorded = found
        params = recorded if params is None else params
    if params is None:
        params = spec.params_cls()
    if not isinstance(params, spec.params_cls):
        raise AssetParameterError(f"asset {name!r} takes {spec.params_cls.__name__}, not {type(params).__name__}")
    return spec, params
