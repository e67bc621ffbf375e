"""The scene stage: a Mitsuba scene (XML file, bundled name, dict) -> :class:`SceneModel`.

The first stage of the pipeline and the only one that reads Mitsuba's shapes and BSDFs: it loads
the scene (shapes kept apart), turns every shape into world-space triangles (meshes as loaded,
OBJ polygons re-triangulated, analytic shapes tessellated), gives each triangle its normal, area,
diffuse reflectance and emitted radiance, classifies its material (one rule per Mitsuba BSDF),
and keeps the non-area emitters as plain parameters.  Everything downstream reads only the model.

Modules: :mod:`.model` (the model and the import), :mod:`.materials` (BSDF classes,
reflectance, albedo), :mod:`.tessellate` (triangles of every shape), :mod:`.polygon` (the seed's
polygon triangulation).
"""

from .materials import classify_bsdf
from .model import (
    EmitterModel,
    SceneModel,
    ShapeModel,
    bundled_scenes,
    load_scene,
    resolve_scene,
)

__all__ = ["EmitterModel", "SceneModel", "ShapeModel", "bundled_scenes", "classify_bsdf",
           "load_scene", "resolve_scene"]
