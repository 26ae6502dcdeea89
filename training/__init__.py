"""clothnav training."""
