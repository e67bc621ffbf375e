"""The render stage: images of a solution.  :mod:`.images` renders (hybrid, preview or path) and
writes EXR/PNG, :mod:`.flythrough` renders camera orbits from one solve, :mod:`.export` writes
one vertex-coloured mesh (PLY, glTF),
:mod:`.denoise` denoises stills with Intel Open Image Denoise (albedo and normal AOVs)."""
