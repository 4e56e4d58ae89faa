"""LDR-FLIP in numpy: Andersson, Nilsson, Akenine-Möller, Oskarsson, Åström and Fairchild,
"FLIP: A Difference Evaluator for Alternating Images", HPG 2020. The metric where the
``flip-evaluator`` package is missing (no wheel for Python 3.14, none of 1.7 for macOS x64).

Both images are sRGB in [0, 1], (H, W, 3). The colour pipeline: sRGB to linear RGB to XYZ to
YCxCz (opponent space), each channel filtered by the contrast sensitivity of the eye at the
viewing distance (a Gaussian for the achromatic and red-green channels, a sum of two for
blue-yellow), back to linear RGB clamped to [0, 1], CIELab with the Hunt adjustment (a and b
scaled by 0.01 L), the HyAB distance, raised to 0.7 and compressed to [0, 1] (the lower 0.4
of the largest distance, green to blue, maps to [0, 0.95]). The feature pipeline: edges
(first derivative of a Gaussian) and points (second derivative) on the achromatic channel,
the larger difference of their magnitudes to the power 0.5. The error is the colour error to
the power (1 - the feature error).

Where the paper leaves a choice, it follows NVIDIA's reference (github.com/NVlabs/flip, the C++
that flip-evaluator wraps), so the two agree to float rounding: the default viewing conditions
(0.7 m from a 0.7 m wide 3840-pixel monitor, about 67 pixels per degree); separable filters,
each 1D Gaussian normalised to sum 1 and the two blue-yellow ones jointly, the derivative
filters' positive and negative weights to +1 and -1; filter radii from the widest Gaussian,
3 standard deviations; and samples past the border taken from the edge pixel. Vectorised: each
filter tap is one multiply-add over the stacked channels of both images."""
from __future__ import annotations

import math

import numpy as np


def pixels_per_degree(distance_m: float, width_px: float, width_m: float) -> float:
    """How many pixels one degree of visual angle spans on a monitor ``width_m`` wide with
    ``width_px`` pixels across, seen from ``distance_m``."""
    return distance_m * (width_px / width_m) * math.pi / 180.0


PPD = pixels_per_degree(0.7, 3840.0, 0.7)  # ~67.02, flip-evaluator's default

# The contrast sensitivity functions as Gaussians a * sqrt(pi / b) * exp(-pi^2 x^2 / b), x in
# degrees: (a, b) per YCxCz channel; blue-yellow is the sum of two (the paper's Table 1).
CSF_ACHROMATIC = (1.0, 0.0047)
CSF_RED_GREEN = (1.0, 0.0053)
CSF_BLUE_YELLOW = ((34.1, 0.04), (13.5, 0.025))
COLOUR_POWER = 0.7         # q_c
CUTOFF_SHARE = 0.4         # p_c: the share of the largest distance ...
CUTOFF_ERROR = 0.95        # p_t: ... that maps to this error
FEATURE_WIDTH = 0.082      # w: the feature detectors' width in degrees
FEATURE_POWER = 0.5        # q_f

# Linear sRGB <-> CIE XYZ (D65), and the D65 white the Lab and YCxCz spaces are relative to.
RGB_TO_XYZ = np.array([[10135552 / 24577794, 8788810 / 24577794, 4435075 / 24577794],
                       [2613072 / 12288897, 8788810 / 12288897, 887015 / 12288897],
                       [1425312 / 73733382, 8788810 / 73733382, 70074185 / 73733382]])
XYZ_TO_RGB = np.array([[3.241003275, -1.537398934, -0.498615861],
                       [-0.969224334, 1.875930071, 0.041554224],
                       [0.055639423, -0.204011202, 1.057148933]])
WHITE = np.array([0.950428545, 1.0, 1.088900371])
_LAB_DELTA = 6.0 / 29.0


def srgb_to_linear(srgb: np.ndarray) -> np.ndarray:
    return np.where(srgb <= 0.04045, srgb / 12.92, ((srgb + 0.055) / 1.055) ** 2.4)


def _apply(matrix: np.ndarray, image: np.ndarray) -> np.ndarray:
    """A 3x3 matrix applied to the last axis."""
    return image @ matrix.T.astype(image.dtype)


def xyz_to_ycxcz(xyz: np.ndarray) -> np.ndarray:
    x, y, z = np.moveaxis(xyz / WHITE.astype(xyz.dtype), -1, 0)
    return np.stack([116.0 * y - 16.0, 500.0 * (x - y), 200.0 * (y - z)], axis=-1)


def ycxcz_to_xyz(ycxcz: np.ndarray) -> np.ndarray:
    big_y, cx, cz = np.moveaxis(ycxcz, -1, 0)
    y = (big_y + 16.0) / 116.0
    return np.stack([y + cx / 500.0, y, y - cz / 200.0], axis=-1) * WHITE.astype(ycxcz.dtype)


def xyz_to_lab(xyz: np.ndarray) -> np.ndarray:
    t = xyz / WHITE.astype(xyz.dtype)
    f = np.where(t > _LAB_DELTA ** 3, np.cbrt(t), t / (3.0 * _LAB_DELTA ** 2) + 4.0 / 29.0)
    fx, fy, fz = np.moveaxis(f, -1, 0)
    return np.stack([116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz)], axis=-1)


def hunt(lab: np.ndarray) -> np.ndarray:
    """Chroma grows with lightness (the Hunt effect): a and b scaled by 0.01 L."""
    lightness = lab[..., :1]
    return np.concatenate([lightness, 0.01 * lightness * lab[..., 1:]], axis=-1)


def hyab(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """City-block distance in lightness plus Euclidean in the chromatic plane."""
    d = a - b
    return np.abs(d[..., 0]) + np.sqrt(d[..., 1] ** 2 + d[..., 2] ** 2)


def _max_distance() -> float:
    """The HyAB distance (to the colour power) of green and blue, the most distant primaries."""
    green, blue = (hunt(xyz_to_lab(RGB_TO_XYZ @ np.array(c, np.float64))) for c in ((0, 1, 0), (0, 0, 1)))
    return float(hyab(green, blue)) ** COLOUR_POWER


CMAX = _max_distance()


def _normalised(weights: np.ndarray, total) -> np.ndarray:
    return weights / np.where(total > 0.0, total, 1.0)


def csf_filters(ppd: float = PPD) -> np.ndarray:
    """The spatial filters as 1D kernels, (4, 2r + 1): achromatic, red-green, and the two
    blue-yellow Gaussians; filtering x then y with one kernel gives its 2D Gaussian, and the
    blue-yellow channel is the sum of the last two (each scaled by sqrt of its 2D weight, the
    pair normalised so that the 2D sum is 1)."""
    widest = max(b for _a, b in (CSF_ACHROMATIC, CSF_RED_GREEN) + CSF_BLUE_YELLOW)
    radius = int(math.ceil(3.0 * math.sqrt(widest / (2.0 * math.pi ** 2)) * ppd))
    x2 = (np.arange(-radius, radius + 1, dtype=np.float64) / ppd) ** 2

    def gaussian(a, b, scale):
        return scale(a * math.sqrt(math.pi / b)) * np.exp(-math.pi ** 2 * x2 / b)

    achromatic, red_green = (gaussian(a, b, float) for a, b in (CSF_ACHROMATIC, CSF_RED_GREEN))
    by1, by2 = (gaussian(a, b, math.sqrt) for a, b in CSF_BLUE_YELLOW)     # the 2D weight split over x and y
    pair = math.hypot(by1.sum(), by2.sum())
    return np.stack([_normalised(achromatic, achromatic.sum()), _normalised(red_green, red_green.sum()),
                     _normalised(by1, pair), _normalised(by2, pair)])


def feature_filters(ppd: float = PPD) -> np.ndarray:
    """The feature detectors as 1D kernels, (3, 2r + 1): a Gaussian of standard deviation
    w/2 degrees (summing to 1), its first derivative and its second (each with its positive
    weights summing to 1 and its negative ones to -1)."""
    sigma = 0.5 * FEATURE_WIDTH * ppd
    radius = int(math.ceil(3.0 * sigma))
    x = np.arange(-radius, radius + 1, dtype=np.float64)
    g = np.exp(-x * x / (2.0 * sigma * sigma))
    first, second = -x * g, (x * x / (sigma * sigma) - 1.0) * g

    def signed(k):
        positive, negative = k[k > 0].sum(), -k[k < 0].sum()
        return np.where(k > 0, _normalised(k, positive), _normalised(k, negative))

    return np.stack([_normalised(g, g.sum()), signed(first), signed(second)])


def _correlate(stack: np.ndarray, kernels: np.ndarray, axis: int) -> np.ndarray:
    """Each channel (axis -3) of ``stack`` correlated along ``axis`` (-2 rows, -1 columns) with
    its own kernel, samples past the border clamped to the edge; a one-channel stack goes
    through every kernel."""
    n, radius = stack.shape[axis], kernels.shape[1] // 2
    pad = [(0, 0)] * stack.ndim
    pad[axis] = (radius, radius)
    padded = np.pad(stack, pad, mode="edge")
    shape = list(stack.shape)
    shape[-3] = kernels.shape[0]
    out, term = np.zeros(shape, stack.dtype), np.empty(shape, stack.dtype)
    weights = kernels.astype(stack.dtype)[:, :, None, None]
    window = [slice(None)] * stack.ndim
    for k in range(kernels.shape[1]):
        window[axis] = slice(k, k + n)
        np.multiply(padded[tuple(window)], weights[:, k], out=term)
        out += term
    return out


def colour_error(ycxcz: np.ndarray, ppd: float = PPD) -> np.ndarray:
    """(H, W) colour error of the two images in ``ycxcz`` (2, H, W, 3), in [0, 1]."""
    kernels = csf_filters(ppd)
    channels = np.moveaxis(ycxcz, -1, 1)[:, [0, 1, 2, 2]]       # (2, 4, H, W): Y, Cx, Cz, Cz
    filtered = _correlate(_correlate(channels, kernels, -1), kernels, -2)
    opponent = np.stack([filtered[:, 0], filtered[:, 1], filtered[:, 2] + filtered[:, 3]], axis=-1)
    rgb = np.clip(_apply(XYZ_TO_RGB, ycxcz_to_xyz(opponent)), 0.0, 1.0)
    lab = hunt(xyz_to_lab(_apply(RGB_TO_XYZ, rgb)))
    distance = hyab(lab[0], lab[1]) ** COLOUR_POWER
    knee = CUTOFF_SHARE * CMAX
    return np.where(distance < knee, distance * (CUTOFF_ERROR / knee),
                    CUTOFF_ERROR + (distance - knee) / (CMAX - knee) * (1.0 - CUTOFF_ERROR))


def feature_error(ycxcz: np.ndarray, ppd: float = PPD) -> np.ndarray:
    """(H, W) feature error, in [0, 1], of the achromatic channels of ``ycxcz`` (2, H, W, 3)."""
    kernels = feature_filters(ppd)
    gray = ((ycxcz[..., 0] + 16.0) / 116.0)[:, None]            # (2, 1, H, W), lightness in [0, 1]
    across = _correlate(gray, kernels, -1)                      # (2, 3, H, W): G, G', G'' along x
    # down the columns: G'(x) and G''(x) by G(y), G(x) by G'(y) and G''(y)
    both = _correlate(across[:, [1, 2, 0, 0]], kernels[[0, 0, 1, 2]], -2)
    edges = np.hypot(both[:, 0], both[:, 2])
    points = np.hypot(both[:, 1], both[:, 3])
    difference = np.maximum(np.abs(edges[0] - edges[1]), np.abs(points[0] - points[1])) / math.sqrt(2.0)
    return np.clip(difference, 0.0, 1.0) ** FEATURE_POWER


def flip_ldr(reference: np.ndarray, test: np.ndarray, ppd: float = PPD) -> np.ndarray:
    """Per-pixel LDR-FLIP (H, W), float32 in [0, 1], of two sRGB images (H, W, 3). Values past
    [0, 1] are clamped; NaN counts as 0 (as the reference's clamp leaves it)."""
    ref, got = (np.asarray(image, np.float32) for image in (reference, test))
    if ref.shape != got.shape or ref.ndim != 3 or ref.shape[2] != 3:
        raise ValueError(f"expected two (H, W, 3) images of one size, got {ref.shape} and {got.shape}")
    if not (math.isfinite(ppd) and ppd > 0.0):
        raise ValueError(f"pixels per degree must be finite and positive, got {ppd}")
    if ref.size == 0:
        return np.zeros(ref.shape[:2], np.float32)
    pair = np.clip(np.nan_to_num(np.stack([ref, got]), nan=0.0, posinf=1.0, neginf=0.0), 0.0, 1.0)
    ycxcz = xyz_to_ycxcz(_apply(RGB_TO_XYZ, srgb_to_linear(pair)))
    colour, feature = colour_error(ycxcz, ppd), feature_error(ycxcz, ppd)
    return np.power(colour, 1.0 - feature).astype(np.float32)
