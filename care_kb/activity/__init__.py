"""activity layer (see DESIGN.md)."""
