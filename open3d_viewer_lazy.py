"""Open3D without its Plotly / Dash web viewer at import time: the viewer loads when first called.

``import open3d`` imports ``open3d.visualization.draw_plotly``, which imports Plotly and Dash at module
level: 0.49 of Open3D's 1.31 s import here (``python -X importtime -c "import open3d"``), paid by every
process that meshes, registers or scores (each mission, sweep worker and test worker), while nothing in
leafnbv draws with Plotly.  :func:`install` puts a stand-in for that one module in ``sys.modules`` before
Open3D is imported; its three public functions load the real module the first time one is called, so
``open3d.visualization.draw_plotly(...)`` still works.  Nothing happens when Open3D is already imported.
"""

from __future__ import annotations

import importlib.util
import sys
import types
from pathlib import Path

MODULE = "open3d.visualization.draw_plotly"
PUBLIC = ("get_plotly_fig", "draw_plotly", "draw_plotly_server")
"""What ``open3d.visualization`` imports from the module (Open3D 0.19)."""


def _real() -> types.ModuleType:
    """The real module, loaded from its file in place of the stand-in."""
    stub = sys.modules.get(MODULE)
    if stub is not None and not getattr(stub, "__leafnbv_stand_in__", False):
        return stub
    import open3d.visualization as vis

    path = Path(vis.__file__).with_name("draw_plotly.py")
    spec = importlib.util.spec_from_file_location(MODULE, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[MODULE] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        sys.modules[MODULE] = stub
        raise
    for name in PUBLIC:  # what `from .draw_plotly import ...` bound in the package
        setattr(vis, name, getattr(module, name))
    return module


def _deferred(name: str):
    def call(*args, **kwargs):
        return getattr(_real(), name)(*args, **kwargs)

    call.__name__ = call.__qualname__ = name
    call.__doc__ = f"Open3D's ``{name}``, loaded (with Plotly and Dash) on first call."
    return call


def install() -> bool:
    """Register the stand-in; True if it was registered (False: Open3D or the module is already loaded)."""
    if "open3d" in sys.modules or MODULE in sys.modules:
        return False
    stub = types.ModuleType(MODULE, "Stand-in for Open3D's Plotly viewer (leafnbv.open3d_viewer_lazy).")
    stub.__leafnbv_stand_in__ = True
    for name in PUBLIC:
        setattr(stub, name, _deferred(name))
    sys.modules[MODULE] = stub
    return True
