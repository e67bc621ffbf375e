"""The ``discrad`` command line: a thin layer over the library.

:mod:`.app` holds the group (:data:`main`), its error contract and output helpers, :mod:`.options`
the options shared by several commands; each command group is one module, registered here.
"""

from . import demo, info, render, reports, solve
from .app import main

for _cmd in (info.doctor, info.scene_info, solve.solve, solve.bench, demo.demo, render.render,
             render.flythrough, render.export_cmd, reports.reference, reports.compare,
             reports.report):
    main.add_command(_cmd)

__all__ = ["main"]
