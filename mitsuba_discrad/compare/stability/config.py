"""The stability suite's settings per preset (:data:`CONFIG`) and the items' titles
(:data:`TITLES`)."""

from __future__ import annotations

#: the walkthrough figure's hybrid frames: ``"defaults"``, ``discrad render``'s defaults at the
#: time of the run (:func:`.walkthrough.render_defaults`), or a dict of spp, direct, gather, denoise
WALK_HYBRID = "defaults"

#: per-preset settings of each item
CONFIG = {
    "quick": {
        "res": (128, 128), "ref_spp": 1024,
        "thin-wall": {"voxel_size": 1 / 16, "thickness_voxels": [4, 2, 1, 0.5, 0.25, 0.04],
                      "res": (64, 64), "spp": 16, "sphere_radius": 4.0},
        "sub-voxel": {"resolutions": [16, 24, 32, 48, 64], "ref_spp": 2048, "spp": 32,
                      "sphere_radius": 4.0},
        "reflectance": {"rhos": [0.5, 0.8, 0.9, 0.95, 0.99], "resolution": 12,
                        "sphere_radius": 3.0, "solvers": ["jacobi", "gauss-seidel"]},
        "ray-effect": {"radii": [1.5, 2.0, 3.0, 4.0, 6.0], "resolution": 32, "spp": 32},
        "corners": {"resolution": 32, "sphere_radius": 4.0, "spp": 64},
        "caustics": {"resolution": 48, "sphere_radius": 6.0, "spp": 64},
        "tiny-light": {"scales": [1.0, 0.25, 0.05], "path_spp": [16, 64, 256],
                       "resolution": 32, "sphere_radius": 4.0, "spp": 32},
        "spot-shadow": {"resolutions": [16, 24, 32, 48, 64], "object_radius": 0.25,
                        "intensity": 15.0, "spp": 64, "path_spp": 64, "shadow_fraction": 0.5,
                        "ring_px": 6},
        "window-pane": {"resolution": 32, "sphere_radius": 4.0, "spp": 32, "ref_spp": 1024},
        "blotches": {"scene": "room", "res": (128, 128), "ref_spp": 8192, "spp": None,
                     "path_spp": 64},
        "error-estimate": {"runs": [["cornell-box", "draft"], ["cornell-box", "default"],
                                    ["cornell-box", "high"], ["room", "draft"],
                                    ["room", "default"], ["textured-room", "draft"],
                                    ["textured-room", "default"], ["spot-stage", "draft"],
                                    ["spot-stage", "default"]],
                           # 2^19 samples left the room's table-top at +-0.64%: too noisy to
                           # check a factor 2 on errors of 1-3%
                           "ref_samples": 1 << 21, "max_ref_stderr": 0.005},
        "image-resolution": {"sizes": [128, 256, 512],
                             "ref_spp": {"128": 1024, "256": 1024, "512": 512},
                             "path_spp": [4, 16, 64, 256], "repeats": 2,
                             "discrad": [{"resolution": 24, "sphere_radius": 3.0, "spp": 64},
                                         {"resolution": 48, "sphere_radius": 6.0, "spp": 64,
                                          "mesh": "uniform"}]},
        "walkthrough": {"scene": "cornell-box", "res": (128, 128), "frames": [1, 10, 30, 100],
                        "degrees": 24.0, "dolly": 0.25, "ref_views": 8, "ref_spp": 2048,
                        "path_spp": [4, 8, 16, 32, 64, 128, 256, 512, 1024],
                        "hybrid": WALK_HYBRID},
    },
    "full": {
        "res": (256, 256), "ref_spp": 4096,
        "thin-wall": {"voxel_size": 1 / 32, "thickness_voxels": [4, 2, 1, 0.5, 0.25, 0.1, 0.04],
                      "res": (128, 128), "spp": 32, "sphere_radius": 6.0},
        "sub-voxel": {"resolutions": [16, 24, 32, 48, 64, 96, 128], "ref_spp": 8192, "spp": 64,
                      "sphere_radius": 6.0},
        "reflectance": {"rhos": [0.5, 0.8, 0.9, 0.95, 0.98, 0.99], "resolution": 16,
                        "sphere_radius": 4.0, "solvers": ["jacobi", "gauss-seidel"]},
        "ray-effect": {"radii": [1.5, 2.0, 3.0, 4.0, 6.0, 8.0, 10.0], "resolution": 48,
                       "spp": 64},
        "corners": {"resolution": 48, "sphere_radius": 6.0, "spp": 128},
        "caustics": {"resolution": 64, "sphere_radius": 6.0, "spp": 128},
        "tiny-light": {"scales": [1.0, 0.25, 0.1, 0.03], "path_spp": [16, 64, 256, 1024],
                       "resolution": 48, "sphere_radius": 6.0, "spp": 64},
        "spot-shadow": {"resolutions": [16, 24, 32, 48, 64, 96], "object_radius": 0.25,
                        "intensity": 15.0, "spp": 128, "path_spp": 64, "shadow_fraction": 0.5,
                        "ring_px": 12},
        "window-pane": {"resolution": 48, "sphere_radius": 6.0, "spp": 64, "ref_spp": 4096},
        "blotches": {"scene": "room", "res": (256, 256), "ref_spp": 8192, "spp": None,
                     "path_spp": 64},
        "error-estimate": {"runs": [[sc, lv] for sc in ("cornell-box", "room", "textured-room",
                                                        "spot-stage")
                                    for lv in ("draft", "default", "high")],
                           "ref_samples": 1 << 21, "max_ref_stderr": 0.005},
        "image-resolution": {"sizes": [128, 256, 512, 1024],
                             "ref_spp": {"128": 4096, "256": 4096, "512": 2048, "1024": 1024},
                             "path_spp": [4, 16, 64, 256, 1024], "repeats": 3,
                             "discrad": [{"resolution": 24, "sphere_radius": 3.0, "spp": 32},
                                         {"resolution": 48, "sphere_radius": 6.0, "spp": 32,
                                          "mesh": "uniform"},
                                         {"resolution": 64, "sphere_radius": 6.0, "spp": 32,
                                          "mesh": "uniform"}]},
        "walkthrough": {"scene": "cornell-box", "res": (256, 256), "frames": [1, 10, 30, 100],
                        "degrees": 24.0, "dolly": 0.25, "ref_views": 12, "ref_spp": 4096,
                        "path_spp": [4, 8, 16, 32, 64, 128, 256, 512, 1024],
                        "hybrid": WALK_HYBRID},
    },
}

TITLES = {
    "thin-wall": "Thin-wall leak: light in the dark room as the wall thins below a voxel",
    "sub-voxel": "Features smaller than a voxel: the room's lamp, lampshade and table legs",
    "reflectance": "Reflectance up to 0.99: sweeps and error in the furnace",
    "ray-effect": "Few directions: the ray effect (error versus direction count)",
    "corners": "Dark corner lines, with and without simple-point removal",
    "caustics": "Caustics under the glass sphere: what the hybrid misses",
    "tiny-light": "A tiny bright light: path-tracer noise versus discrad",
    "spot-shadow": "Shadows at coarse resolution: a small sphere under a spot light",
    "window-pane": "A room lit by the sun through a window pane (thindielectric)",
    "blotches": "Blotches: the blurred relMSE (low-frequency error) per render mode",
    "error-estimate": "The solve's error estimate against its true error versus path",
    "image-resolution": "Image resolution: discrad versus path at 128 to 512 pixels wide",
    "walkthrough": "Walkthrough: one solve and N views against N path / path + OIDN frames",
}
