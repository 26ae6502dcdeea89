"""clothnav systems."""
