"""The display stage: from element radiance to Gouraud-shaded meshes.  :mod:`.meshes` builds one
display mesh per shape (``MeshParams``, ``DisplayMesh``), :mod:`.subdivide` splits facets where
the radiance varies, :mod:`.transfer` gives vertices the radiance of the elements around them
(split at creases), through the kernel lookup of :mod:`.point_radiance`."""
