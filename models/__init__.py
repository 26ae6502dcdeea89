"""clothnav models."""
