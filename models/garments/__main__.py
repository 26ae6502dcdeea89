"""`python -m models.garments ...`: see `models.garments.cli`.

An entry point, imported by nothing: it may reach up to diagrams/ for the `check` command
and `render --task` (which build a task's Diagram), where the package itself may not.
"""

import sys

from diagrams.garment_check import add_check_command, run_check, run_render_in_task
from models.garments.cli import main

sys.exit(
    main(extensions={"check": (add_check_command, run_check)}, render_in_task=run_render_in_task)
)
