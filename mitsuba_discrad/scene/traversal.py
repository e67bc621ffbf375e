"""What a Mitsuba object holds: its nested objects by parameter name (one traversal callback
for :mod:`.materials` and :mod:`.principled`)."""

from __future__ import annotations


def children(obj) -> dict:
    """The Mitsuba objects a Mitsuba object holds (nested BSDFs, textures), by parameter name."""
    import mitsuba as mi

    class _Children(mi.TraversalCallback):
        def __init__(self):
            mi.TraversalCallback.__init__(self)
            self.found = {}

        def put(self, name, value, flags, cpptype=None):
            if isinstance(value, mi.Object):
                self.found[name] = value

    cb = _Children()
    obj.traverse(cb)
    return cb.found
