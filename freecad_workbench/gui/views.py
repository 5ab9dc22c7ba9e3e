"""Registers the GUI's view providers with ``freecad_workbench.features.views`` (GUI only).

Called once by ``InitGui.py`` at GUI start-up, so objects made through ``freecad_workbench.api``
get their view provider without the api importing any GUI module.
"""

from __future__ import annotations

from freecad_workbench.features import views


def register() -> None:
    from freecad_workbench.gui.view_stage import ViewProviderStage
    from freecad_workbench.gui.view_tessellation import ViewProviderTessellation

    views.register("tessellation", ViewProviderTessellation)
    views.register("stage", ViewProviderStage)
