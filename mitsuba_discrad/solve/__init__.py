"""The solve stage: ``L`` per element.  :mod:`.pipeline` runs every stage from a scene
(``Params``, ``Result``, ``solve_scene``); :mod:`.direct` shoots the emitters' direct light;
:mod:`.sweeps` iterates Jacobi / Gauss-Seidel over the transport; :mod:`.bench` measures the
solver's throughput."""
