"""The solution stage: a solved scene in memory (:class:`Solution`), its on-disk format
(:mod:`.format`, the only module that knows the files) and binding it to Mitsuba scenes
(:mod:`.binding`)."""

from .format import Solution, as_solution, read_elements, read_manifest, write

__all__ = ["Solution", "as_solution", "read_elements", "read_manifest", "write"]
