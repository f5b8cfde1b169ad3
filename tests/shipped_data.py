"""The test data the repository ships: MovingAI maps with their first scenario."""

from pathlib import Path

MOVINGAI = Path(__file__).resolve().parents[1] / "bench" / "data" / "movingai"
