"""clothnav diagrams."""
