"""The comparison's presets: the method ladders of ``discrad compare`` and ``discrad report``.

A preset names the image size, the reference's samples and one ladder per method; each rung is a
*spec* (a dict, see :mod:`.methods`) that :func:`build_specs` lists and :func:`spec_name` names.
:data:`PRESET_NOTES` describes them for the reports' index (keep it in step with
:data:`PRESETS`).
"""

from __future__ import annotations

_BASE_LADDER = [  # discrad configurations of both presets
    {"resolution": 24, "sphere_radius": 3.0},
    {"resolution": 32, "sphere_radius": 4.0},
    {"resolution": 48, "sphere_radius": 4.0},
    {"resolution": 48, "sphere_radius": 6.0},
    {"resolution": 48, "sphere_radius": 6.0, "mesh": "uniform"},
]

#: The ladders.  ``quick`` finishes in minutes on 2 cores; ``full`` is documented in
#: reports/README.md with its run time.
PRESETS = {
    "quick": {
        "res": (256, 256), "ref_spp": 1024,
        "discrad": [*_BASE_LADDER, {"resolution": 64, "sphere_radius": 6.0, "mesh": "uniform"}],
        "discrad_spp": 64,
        "path": [4, 16, 64, 256],
        "bake": [4, 16, 64], "bake_mesh_resolution": 32,
        "ptracer": [16, 64],
        "path_oidn": [4, 16, 64, 256],
        "repeats": 2,
    },
    "full": {
        "res": (512, 512), "ref_spp": 8192,
        "discrad": [
            *_BASE_LADDER,
            {"resolution": 64, "sphere_radius": 6.0},
            {"resolution": 64, "sphere_radius": 6.0, "mesh": "uniform"},
            {"resolution": 96, "sphere_radius": 6.0},
            {"resolution": 96, "sphere_radius": 8.0, "mesh": "uniform"},
            {"resolution": 128, "sphere_radius": 8.0, "mesh": "uniform"},
        ],
        "discrad_spp": 32,
        "path": [4, 16, 64, 256, 1024, 4096],
        "bake": [4, 16, 64, 256, 1024], "bake_mesh_resolution": 64,
        "ptracer": [16, 64, 256, 1024],
        "path_oidn": [4, 16, 64, 256, 1024],
        "repeats": 3,
    },
}
METHOD_CHOICES = ("discrad", "path", "bake", "ptracer", "path-oidn")


def spec_name(spec: dict) -> str:
    """The run name of a spec (``discrad-r48-R4-uniform``, ``path-00064``, ``bake-00016``,
    ``path-oidn-00016``)."""
    m = spec["method"]
    if m == "discrad":
        s = f"discrad-r{spec['resolution']}-R{spec['sphere_radius']:g}"
        if spec.get("mesh"):
            s += f"-{spec['mesh']}"
        if spec.get("direct") == "discrete":
            s += "-discrete"
        return s
    if m == "bake":
        return f"bake-{spec['samples']:05d}"
    return f"{m}-{spec['spp']:05d}"


def build_specs(cfg: dict, methods=METHOD_CHOICES) -> list[dict]:
    """The method specs of a preset (only ``methods``)."""
    specs = []
    if "discrad" in methods:
        for d in cfg["discrad"]:
            specs.append({"method": "discrad", "spp": cfg["discrad_spp"], **d})
    if "path" in methods:
        specs += [{"method": "path", "spp": s} for s in cfg["path"]]
    if "bake" in methods:
        specs += [{"method": "bake", "samples": s, "mesh_resolution": cfg["bake_mesh_resolution"],
                   "spp": cfg["discrad_spp"]} for s in cfg["bake"]]
    if "ptracer" in methods:
        specs += [{"method": "ptracer", "spp": s} for s in cfg["ptracer"]]
    if "path-oidn" in methods:
        specs += [{"method": "path-oidn", "spp": s} for s in cfg.get("path_oidn", [])]
    return specs


PRESET_NOTES = [
    "Presets (`discrad report --preset quick|full`, `discrad compare --preset ...`):", "",
    "| preset | Cornell box | ladders | stability suite |", "|---|---|---|---|",
    "| quick | 256x256, reference 1024 spp | discrad 6 configurations (voxel resolution 24-64, "
    "sphere radius 3-6), path 4-256 spp, vertex bake 4-64 samples, ptracer 16-64 spp, "
    "path + OIDN 4-256 spp | "
    "128x128, reference 1024 spp, small ladders |",
    "| full | 512x512, reference 8192 spp | discrad 10 configurations (24-128, R 3-8), path "
    "4-4096 spp, bake 4-1024 samples (mesh 64), ptracer 16-1024 spp, path + OIDN 4-1024 spp | "
    "256x256, reference "
    "4096 spp, longer ladders |", "",
    "Run the full preset with `discrad report --preset full -o reports-full/` (add `--scheduler "
    "tcp://HOST:8786` to spread the runs over a cluster: each run is one Dask task that writes "
    "its own EXR and JSON; output and cache directories must then be shared).", "",
    "Render-mode figures (`figure-modes-<scene>/`, `discrad report --only modes-cornell-box`; "
    "`MODE_LADDERS` in compare/presets.py): quick 128x128, full 256x256, reference 8192 spp; "
    "path and path + OIDN 4-4096 spp; the hybrid radiosity g0 (solves r24-r96, 16-64 spp), "
    "render g1 (r32-r96, 16-256 spp), render g4 (default-r128, 64-1024 spp, and r128 at 4096 "
    "spp), each render scored as it is and denoised; one timing per run.", "",
]


# --------------------------------------------------------------------------------------------
# the render-mode ladders (issue 13): compare/modes.py's figures, one per scene

#: the solves a mode ladder draws from: name -> solve parameters (``{}``: ``discrad solve``'s
#: defaults, the scene's own default resolution)
MODE_SOLVES = {
    "r24": {"resolution": 24, "sphere_radius": 3.0},
    "r32": {"resolution": 32, "sphere_radius": 4.0},
    "r48": {"resolution": 48, "sphere_radius": 6.0},
    "default": {},
    "r96": {"resolution": 96, "sphere_radius": 8.0},
    "r128": {"resolution": 128, "sphere_radius": 8.0},
}
#: the hybrid's modes: ``direct`` and ``gather`` of the integrator, the solves and spp of each
#: rung (every solve x every spp); each render is scored as it is and denoised (OIDN with the
#: albedo and normal AOVs), two points of two curves
_MODES = [
    {"direct": "radiosity", "gather": 0, "solves": ["r24", "r32", "r48", "default", "r96"],
     "spp": [16, 64]},
    {"direct": "render", "gather": 1, "solves": ["r32", "r48", "default", "r96"],
     "spp": [16, 64, 256]},
    {"direct": "render", "gather": 4, "solves": ["default", "r96", "r128"],
     "spp": [64, 256, 1024]},
    # the long end: as long as path's last rung
    {"direct": "render", "gather": 4, "solves": ["r128"], "spp": [4096]},
]
#: per preset: image size, reference spp, the path (and path + OIDN: the same images
#: denoised) spp ladder, the hybrid's modes; ``scenes``: one figure folder each
MODE_LADDERS = {
    "quick": {"res": (128, 128), "ref_spp": 8192, "path": [4, 16, 64, 256, 1024, 4096],
              "solves": MODE_SOLVES, "modes": _MODES, "scenes": ["cornell-box", "room"]},
    "full": {"res": (256, 256), "ref_spp": 8192, "path": [4, 16, 64, 256, 1024, 4096],
             "solves": MODE_SOLVES, "modes": _MODES, "scenes": ["cornell-box", "room"]},
    #: a 32 px ladder for tests (seconds)
    "tiny": {"res": (32, 32), "ref_spp": 1024, "path": [4, 16, 64, 256],
             "solves": {"r12": {"resolution": 12, "sphere_radius": 2.0},
                        "r16": {"resolution": 16, "sphere_radius": 3.0}},
             "modes": [{"direct": "radiosity", "gather": 0, "solves": ["r12", "r16"],
                        "spp": [4, 16]},
                       {"direct": "render", "gather": 1, "solves": ["r16"], "spp": [4, 16]}],
             "scenes": ["cornell-box"]},
}
