"""The voxel stage: the scene's facets scan-converted into surface elements on a grid
(:mod:`.voxelize`: ``Grid``, ``Elements``), the sparse brick map that rays march through
(:mod:`.bricks`) and the seed's 26-connected topology (:mod:`.topology`: simple points)."""
