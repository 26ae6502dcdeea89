"""Limb models: SDF files of kinematic manipulators made of capsules.

`sphere`, `arm`, `leg` and `upper_body` ship here; each file documents its frame and rest
pose in its header comment (z up, metres). A user's own SDF/URDF limb made of capsules is
given by its path instead of a name.
"""

from pathlib import Path

MANIPULATOR_DIRECTORY = Path(__file__).resolve().parent
MANIPULATOR_NAMES = ("sphere", "arm", "leg", "upper_body")


def manipulator_path(name_or_path: str | Path) -> Path:
    """The SDF file of a shipped limb (`"arm"`), or `name_or_path` itself when it names an
    existing `.sdf`/`.urdf` file. Raises ValueError for anything else."""
    if str(name_or_path) in MANIPULATOR_NAMES:
        return MANIPULATOR_DIRECTORY / f"{name_or_path}.sdf"
    path = Path(name_or_path)
    if path.suffix.lower() in (".sdf", ".urdf") and path.is_file():
        return path
    raise ValueError(
        f"unknown limb {str(name_or_path)!r}: give one of {', '.join(MANIPULATOR_NAMES)} "
        "or the path of an existing .sdf/.urdf file"
    )
