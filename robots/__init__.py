"""Robot descriptions. Each robot is one self-contained MJCF file that MuJoCo and Pinocchio both load."""

from pathlib import Path

ROBOTS_DIR = Path(__file__).resolve().parent
IIWA14_XML = ROBOTS_DIR / "iiwa14" / "iiwa14.xml"
IIWA14_JOINTS = tuple(f"joint{i}" for i in range(1, 8))
IIWA14_FLANGE = "flange"
