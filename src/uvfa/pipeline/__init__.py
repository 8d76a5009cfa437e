"""What the stage scripts share, the top layer: the one place that reads params files, and the DVC contract.

The library below takes typed configs and never reads a params file; the stages of the three ``dvc.yaml`` files
read theirs only through :mod:`uvfa.pipeline.params` (every section and key checked, what a stage read
recorded), and :mod:`uvfa.pipeline.contract` checks that each stage reads exactly the params and opens only the
files its ``dvc.yaml`` entry declares (the import closures its deps must cover, the check inside a stage).
``stages/_common.py`` keeps what must run before numpy and torch load (the kernel pins, the audit hook) and the
run wrapper.
"""

from __future__ import annotations

# Loaded on first use (uvfa.core.lazy, PEP 562), not at import, as in the layers below.
from typing import TYPE_CHECKING

from uvfa.core.lazy import exports

if TYPE_CHECKING:  # what the names are, for type checkers and readers; at run time __getattr__ loads them
    from uvfa.pipeline.contract import (
        DATA,
        DVC_FILES,
        ROOT,
        check_contract,
        command,
        covered,
        declared_params,
        declared_paths,
        first_item,
        import_closure,
        imports_of,
        module_file,
        repo_root,
        required_deps,
        resolve_item,
        script_of,
        stage_entry,
        wdir_of,
    )
    from uvfa.pipeline.params import LOADED, Params, ParamsProbed, as_dict, load_params, params_done, params_read

#: public name -> the module of uvfa.pipeline that defines it
_EXPORTS: dict[str, str] = {
    "as_dict": "params",
    "check_contract": "contract",
    "command": "contract",
    "covered": "contract",
    "DATA": "contract",
    "declared_params": "contract",
    "declared_paths": "contract",
    "DVC_FILES": "contract",
    "first_item": "contract",
    "import_closure": "contract",
    "imports_of": "contract",
    "load_params": "params",
    "LOADED": "params",
    "module_file": "contract",
    "params_done": "params",
    "params_read": "params",
    "Params": "params",
    "ParamsProbed": "params",
    "repo_root": "contract",
    "required_deps": "contract",
    "resolve_item": "contract",
    "ROOT": "contract",
    "script_of": "contract",
    "stage_entry": "contract",
    "wdir_of": "contract",
}

__getattr__, __dir__ = exports(__name__, _EXPORTS)

__all__ = [
    "DATA",
    "DVC_FILES",
    "LOADED",
    "Params",
    "ParamsProbed",
    "ROOT",
    "as_dict",
    "check_contract",
    "command",
    "covered",
    "declared_params",
    "declared_paths",
    "first_item",
    "import_closure",
    "imports_of",
    "load_params",
    "module_file",
    "params_done",
    "params_read",
    "repo_root",
    "required_deps",
    "resolve_item",
    "script_of",
    "stage_entry",
    "wdir_of",
]
