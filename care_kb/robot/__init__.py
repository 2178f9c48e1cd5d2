"""robot layer (see DESIGN.md)."""
