"""Stage 4, editing: a tessellation changed by edits (insert, remove, move, merge, freeze, seed
lines and rings, paint, relax) that regrow only their active area, with undo and redo.

Takes a ``Tessellation`` (stage 3); gives one back (``TessellationEditor.to_tessellation``).
``editor`` holds the operations, ``slots`` the field-slot bookkeeping after an edit,
``surface_picks`` turns picked points into vertices and paths, ``tessfile`` saves and loads the
whole editing state as a ``.tess`` file.
"""
