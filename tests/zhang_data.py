"""Zhang's 1998 data (tests/data/zhang1998), loaded in metres."""
from pathlib import Path

import numpy as np

from zhang_calib.core.types import Board, Observations, View

DATA = Path(__file__).parent / "data" / "zhang1998"
INCH = 0.0254


def observations() -> Observations:
    board = np.loadtxt(DATA / "Model.txt").reshape(-1, 2) * INCH
    views = [
        View(f"data{i}.txt", np.loadtxt(DATA / f"data{i}.txt").reshape(-1, 2), np.arange(len(board)))
        for i in range(1, 6)
    ]
    return Observations((640, 480), Board(board), views)


def published():
    """Zhang's published result: K, (k1, k2), and per view (R, t in metres)."""
    numbers = np.array((DATA / "published-result.txt").read_text().split(), dtype=float)
    alpha, gamma, beta, u0, v0, k1, k2 = numbers[:7]
    K = np.array([[alpha, gamma, u0], [0.0, beta, v0], [0.0, 0.0, 1.0]])
    poses = []
    for i in range(5):
        block = numbers[7 + 12 * i: 19 + 12 * i]
        poses.append((block[:9].reshape(3, 3), block[9:] * INCH))
    return K, (k1, k2), poses
