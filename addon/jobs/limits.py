"""Limits every job checks alike (the CLI and the Blender verbs read them from here)."""

MAX_FRAME = 1_048_574        # Blender's MAXFRAME (and -MAXFRAME its lowest)
