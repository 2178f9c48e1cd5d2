"""symbolic layer (see DESIGN.md)."""
