"""Up-axis conversions between Blender (Z up) and Y-up engines and assets."""
import numpy as np

# (x, y, z)_Y-up → (x, −z, y)_Z-up, and its inverse.
Y_UP_TO_Z_UP = np.array([[1, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]], dtype=np.float64)
Z_UP_TO_Y_UP = Y_UP_TO_Z_UP.T.copy()


def scaled(matrix: np.ndarray, scale: float) -> np.ndarray:
    out = matrix.copy()
    out[:3, :3] *= scale
    return out
