"""The artist's hair material as the preview's look (no bpy).

A groom already carries a material, usually Blender's Principled Hair BSDF; colouring it a second
time in the Hair Preview panel makes the two drift apart. ``HairMaterial`` holds the inputs of
that node (or a plain surface colour) and ``preview_look`` turns them into the ObjectLook fields
the preview's Kajiya-Kay shading takes, following what Cycles does with the same inputs
(src/kernel/svm/closure.h, closure/bsdf_util.h, closure/bsdf_principled_hair_chiang.h):

- absorption sigma_a per unit fibre radius: given (Absorption), from melanin (Cycles'
  eumelanin (0.506, 0.841, 1.653) and pheomelanin (0.343, 0.733, 1.924) coefficients, quantity
  -ln(max(1 - melanin, 1e-4)), Bitterli's redness split) plus the tint, or from the colour
  (Direct Coloring) by Chiang et al. 2016's inversion sigma_a = (ln c / f(beta_n))^2;
- the base colour: that inversion run forwards, c = exp(-sqrt(sigma_a) f(beta_n)), the albedo of
  a hair volume the fit was made for (so Direct Coloring's colour comes back unchanged), averaged
  over the per-strand randomisation;
- the highlights: R (primary, the light's colour) and TRT (secondary, the hair's colour) lobes,
  tilted by 2 and 4 times the cuticle angle, as wide as Chiang's longitudinal variances (Huang:
  the GGX roughness), their strengths the lobes' energies (cross-section averaged Fresnel and TRT
  transmission) spread over the preview's unnormalised cos^p lobes.

docs/hair_material.md has the table: each input, the preview field, the formula and why.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, fields

import numpy as np

from ..strands import HairError

PARAMETRIZATIONS = ("ABSORPTION", "MELANIN", "COLOR")
MODELS = ("CHIANG", "HUANG", "PLAIN")          # PLAIN: no hair BSDF, a surface colour only
EUMELANIN = np.array([0.506, 0.841, 1.653])    # Cycles' sigma_a per unit concentration
PHEOMELANIN = np.array([0.343, 0.733, 1.924])
MIN_UNPIGMENTED = 1e-4                         # Cycles: melanin quantity -ln(max(1 - m, 1e-4)) <= 9.2
MIN_REFLECTANCE = 1e-6                         # a colour channel of 0 would be an infinite absorption
MAX_ABSORPTION = 1e4                           # sigma_a per radius: exp(-sqrt(1e4) * 3.4) is 0 in float64
MIN_ROUGHNESS = 1e-3                           # Cycles clamps every roughness to [1e-3, 1]
MAX_SHIFT = 0.5                                # the panel's soft range of both shifts
MAX_EXPONENT = 500.0                           # the panel's soft range of both exponents
MAX_STRENGTH = 2.0                             # the panel's soft range of both strengths
MAX_IOR = 4.0
# Energy of a lobe -> the preview's highlight strength. The preview multiplies a highlight by the
# light's irradiance as Cycles' f cos(theta_i) = M_p A_p N_p does; a lobe of energy A_p spreads
# over the azimuth as A_p / (2 pi) on average, where the preview's cone has no azimuth. Measured:
# unshadowed black hair (R alone) previews at 1.13 times Cycles' (docs/hair_material.md).
LOBE_SCALE = 1.0 / (2.0 * math.pi)
RANDOM_SAMPLES = 16                            # per-strand randomisation: midpoints of u in [0, 1]
CROSS_SECTION_SAMPLES = 32                     # offsets h in [0, 1] across the fibre
WHITE = (1.0, 1.0, 1.0)
HAIR_FIELDS = ("base_color", "primary_tint", "primary_shift", "primary_exponent", "primary_strength",
               "secondary_tint", "secondary_shift", "secondary_exponent", "secondary_strength")


def _rgb(value, name: str) -> tuple:
    try:
        rgb = np.asarray(value, dtype=np.float64).reshape(-1)[:3]
    except (TypeError, ValueError):
        raise HairError(f"{name} must be three numbers, got {value!r}") from None
    if rgb.size != 3:
        raise HairError(f"{name} must be three numbers, got {value!r}")
    return tuple(float(c) for c in rgb)


@dataclass(frozen=True)
class HairMaterial:
    """A Principled Hair BSDF's inputs (their unlinked values) or a plain surface colour.

    Defaults are the node's own in Blender 3.4 to 5.3. Values are kept as read, non-finite and
    out of range ones included: ``preview_look`` guards them, so a hand-typed -1 or 1e30 on the
    node still previews."""
    model: str = "CHIANG"                  # CHIANG | HUANG (Blender 4.0+) | PLAIN
    parametrization: str = "COLOR"         # ABSORPTION | MELANIN | COLOR (Direct Coloring)
    color: tuple = (0.017513, 0.005763, 0.002059)   # Direct Coloring; PLAIN: the surface colour
    melanin: float = 0.8
    melanin_redness: float = 1.0
    tint: tuple = WHITE
    absorption: tuple = (0.245531, 0.52, 1.365)     # sigma_a per unit fibre radius
    roughness: float = 0.3                 # longitudinal (Chiang) / microfacet (Huang)
    radial_roughness: float = 0.3          # azimuthal (Chiang); Huang uses the roughness for both
    coat: float = 0.0                      # Chiang: R lobe roughness times (1 - coat)
    ior: float = 1.55
    offset: float = math.radians(2.0)      # cuticle tilt, radians
    random_color: float = 0.0
    random_roughness: float = 0.0
    aspect_ratio: float = 0.85             # Huang's elliptical cross-section
    reflection: float = 1.0                # Huang: R lobe weight
    transmission: float = 1.0              # Huang: TT lobe weight
    secondary_reflection: float = 1.0      # Huang: TRT lobe weight
    name: str = ""                         # the material, for messages

    def __post_init__(self):
        if self.model not in MODELS:
            raise HairError(f"hair material {self.name!r}: model must be one of {', '.join(MODELS)}, "
                            f"not {self.model!r}")
        if self.parametrization not in PARAMETRIZATIONS:
            raise HairError(f"hair material {self.name!r}: parametrization must be one of "
                            f"{', '.join(PARAMETRIZATIONS)}, not {self.parametrization!r}")
        for f in fields(self):
            value = getattr(self, f.name)
            if f.type == "tuple":
                object.__setattr__(self, f.name, _rgb(value, f"hair material {self.name!r}: {f.name}"))
            elif f.type == "float":
                try:
                    object.__setattr__(self, f.name, float(value))
                except (TypeError, ValueError):
                    raise HairError(f"hair material {self.name!r}: {f.name} must be a number, "
                                    f"got {value!r}") from None

    @classmethod
    def plain(cls, rgb, name: str = "") -> "HairMaterial":
        """A material without a hair BSDF: its surface colour (linear RGB) and nothing else."""
        return cls(model="PLAIN", color=rgb, name=name)


DEFAULT = HairMaterial()


def _clean(value, low: float, high: float, default) -> np.ndarray:
    """``value`` clamped to [low, high], NaN replaced by ``default`` (both per channel)."""
    array = np.asarray(value, dtype=np.float64)
    return np.clip(np.where(np.isnan(array), default, array), low, high)


def albedo_scale(radial_roughness) -> np.ndarray:
    """Chiang et al. 2016's f(beta_n) (Cycles' bsdf_principled_hair_albedo_roughness_scale):
    the colour a hair volume shows is exp(-sqrt(sigma_a) f(beta_n)). beta_n within [0, 1]: the
    fit's range, where f stays between 3.3 and 6."""
    x = np.clip(radial_roughness, 0.0, 1.0)
    return (((((0.245 * x) + 5.574) * x - 10.73) * x + 2.532) * x - 0.215) * x + 5.969


def absorption_from_colour(rgb, radial_roughness) -> np.ndarray:
    """Cycles' sigma_from_reflectance: (ln c / f(beta_n))^2 per channel, with a channel of 0 (an
    infinite absorption) taken as MIN_REFLECTANCE. Like Cycles, c and 1/c give the same sigma."""
    c = _clean(rgb, MIN_REFLECTANCE, 1.0 / MIN_REFLECTANCE, 1.0)
    sigma = np.log(c) / albedo_scale(radial_roughness)[..., None]
    return np.minimum(sigma * sigma, MAX_ABSORPTION)


def _random_factors(amount, count: int = RANDOM_SAMPLES) -> np.ndarray:
    """Cycles' per-strand factor 1 + 2 (u - 0.5) amount at ``count`` midpoints of u: the
    preview shows one colour for a whole object, the mean over its strands."""
    u = (np.arange(count) + 0.5) / count
    return 1.0 + 2.0 * (u - 0.5) * float(_clean(amount, 0.0, 1.0, 0.0))


def absorption(material: HairMaterial, radial_roughness: np.ndarray) -> np.ndarray:
    """sigma_a (N, 3) per unit radius, one row per strand sample; ``radial_roughness`` (N,) is
    each sample's (randomised) beta_n, the melanin randomised over the same N samples of u."""
    if material.parametrization == "ABSORPTION":
        sigma = _clean(material.absorption, 0.0, MAX_ABSORPTION, DEFAULT.absorption)
        return np.broadcast_to(sigma, (len(radial_roughness), 3))
    if material.parametrization == "COLOR":
        return absorption_from_colour(material.color, radial_roughness)
    melanin = _clean(material.melanin, 0.0, 1.0, DEFAULT.melanin) * _random_factors(
        material.random_color, len(radial_roughness))
    quantity = -np.log(np.maximum(1.0 - melanin, MIN_UNPIGMENTED))
    redness = float(_clean(material.melanin_redness, 0.0, 1.0, DEFAULT.melanin_redness))
    pigment = quantity[:, None] * ((1.0 - redness) * EUMELANIN + redness * PHEOMELANIN)
    return np.minimum(pigment + absorption_from_colour(material.tint, radial_roughness), MAX_ABSORPTION)


def fresnel(cos_i, eta: float) -> np.ndarray:
    """Unpolarised dielectric Fresnel reflectance from outside (eta >= 1: no total reflection)."""
    cos_i = np.clip(cos_i, 0.0, 1.0)
    cos_t = np.sqrt(np.maximum(1.0 - (1.0 - cos_i * cos_i) / (eta * eta), 0.0))
    rs = (cos_i - eta * cos_t) / np.maximum(cos_i + eta * cos_t, 1e-12)
    rp = (eta * cos_i - cos_t) / np.maximum(eta * cos_i + cos_t, 1e-12)
    return 0.5 * (rs * rs + rp * rp)


def lobe_energies(sigma: np.ndarray, eta: float) -> tuple:
    """(R, TRT) energies of a fibre seen across (theta = 0), averaged over the offset h: R = f,
    TRT = (1 - f)^2 f T^2 with T = exp(-2 sigma cos(gamma_t)) (Chiang's A_p; sigma per radius).
    R is a float, TRT (3,) averaged over ``sigma``'s rows (the strand samples)."""
    h = (np.arange(CROSS_SECTION_SAMPLES) + 0.5) / CROSS_SECTION_SAMPLES
    f = fresnel(np.sqrt(1.0 - h * h), eta)
    cos_t = np.sqrt(np.maximum(1.0 - (h / eta) ** 2, 0.0))
    inside = np.exp(-4.0 * sigma[:, None, :] * cos_t[None, :, None])      # T^2: in and out twice
    trt = ((1.0 - f) ** 2 * f)[None, :, None] * inside
    return float(f.mean()), trt.mean(axis=(0, 1))


def chiang_variance(beta) -> np.ndarray:
    """Chiang et al. 2016's longitudinal variance v(beta_m) (Cycles' bsdf_hair_chiang_setup)."""
    b = np.clip(beta, MIN_ROUGHNESS, 1.0)
    return (0.726 * b + 0.812 * b * b + 3.7 * b ** 20) ** 2


def exponents(material: HairMaterial) -> tuple:
    """(primary, secondary) exponents. cos^p of the angle d off the mirror cone is
    exp(-p d^2 / 2) near its peak, a Gaussian of variance 1/p: p = 1 / v_R and 1 / v_TRT with
    Chiang's v_TRT = 4 v_R (the coat narrows R alone, as Cycles' m0_roughness). Huang's GGX
    roughness alpha spreads the reflected direction by a variance alpha^2 near its peak."""
    beta = float(_clean(material.roughness, MIN_ROUGHNESS, 1.0, DEFAULT.roughness))
    if material.model == "HUANG":
        v_r = v_trt = beta * beta
    else:
        coat = float(_clean(material.coat, 0.0, 1.0, 0.0))
        v_r, v_trt = chiang_variance((1.0 - coat) * beta), chiang_variance(beta)
    return (float(np.clip(1.0 / v_r, 0.0, MAX_EXPONENT)),
            float(np.clip(1.0 / (4.0 * v_trt), 0.0, MAX_EXPONENT)))


def lobe_width(exponent: float) -> float:
    """The integral of the preview's cos^p(d) over d in [-pi/2, pi/2] (pi at p = 0,
    sqrt(2 pi / p) for large p): a lobe of energy E peaks at E / width."""
    p = max(float(exponent), 0.0)
    return math.sqrt(math.pi) * math.exp(math.lgamma(0.5 * (p + 1.0)) - math.lgamma(0.5 * p + 1.0))


def shifts(material: HairMaterial) -> tuple:
    """(primary, secondary) tangent shifts. The shader tilts the tangent to T + shift N, by
    atan(shift); the cuticle tilt alpha moves R by 2 alpha and TRT by 4 alpha the other way
    (Cycles' hair_alpha_angles), which the shader's opposite signs already are: the renderer's
    defaults (0.08, 0.10) sit near Blender's default 2 degrees (0.070, 0.140)."""
    alpha = float(_clean(material.offset, -math.pi, math.pi, DEFAULT.offset))
    limit = math.atan(MAX_SHIFT)
    return tuple(math.tan(min(max(k * alpha, -limit), limit)) for k in (2.0, 4.0))


def preview_look(material: HairMaterial) -> dict:
    """The ObjectLook fields ``material`` sets: a hair BSDF sets HAIR_FIELDS, a plain colour the
    base colour only (its highlights stay the panel's). Every value is finite and within the
    panel's ranges whatever the inputs. Cached: the overlay asks on every redraw, and a
    material's look only changes with its inputs (a frozen HairMaterial is its own key)."""
    return dict(_look_items(material))


@functools.lru_cache(maxsize=256)
def _look_items(material: HairMaterial) -> tuple:
    return tuple(_preview_look(material).items())


def _preview_look(material: HairMaterial) -> dict:
    if material.model == "PLAIN":
        return {"base_color": tuple(float(c) for c in _clean(material.color, 0.0, 1.0, 0.0))}
    beta = float(_clean(material.roughness, MIN_ROUGHNESS, 1.0, DEFAULT.roughness))
    radial = beta if material.model == "HUANG" else float(
        _clean(material.radial_roughness, MIN_ROUGHNESS, 1.0, DEFAULT.radial_roughness))
    radial_samples = radial * _random_factors(material.random_roughness)
    sigma = absorption(material, radial_samples)
    base = np.exp(-np.sqrt(sigma) * albedo_scale(radial_samples)[:, None]).mean(axis=0)
    eta = float(_clean(material.ior, 1.0, MAX_IOR, DEFAULT.ior))
    r_energy, trt_energy = lobe_energies(sigma, eta)
    if material.model == "HUANG":
        r_energy *= float(_clean(material.reflection, 0.0, 1.0, 1.0))
        trt_energy = trt_energy * float(_clean(material.secondary_reflection, 0.0, 1.0, 1.0))
    # the shader draws the secondary lobe times the base colour: its tint is TRT / base
    ratio = trt_energy / np.maximum(base, MIN_REFLECTANCE)
    peak = float(ratio.max())
    tint = ratio / peak if peak > MIN_REFLECTANCE else np.ones(3)
    p_primary, p_secondary = exponents(material)
    s_primary, s_secondary = shifts(material)
    return {
        "base_color": tuple(float(c) for c in np.clip(base, 0.0, 1.0)),
        "primary_tint": WHITE,                 # Fresnel reflection off the cuticle: uncoloured
        "primary_shift": s_primary, "primary_exponent": p_primary,
        "primary_strength": float(np.clip(LOBE_SCALE * r_energy / lobe_width(p_primary), 0.0, MAX_STRENGTH)),
        "secondary_tint": tuple(float(c) for c in tint),
        "secondary_shift": s_secondary, "secondary_exponent": p_secondary,
        "secondary_strength": float(np.clip(LOBE_SCALE * peak / lobe_width(p_secondary), 0.0, MAX_STRENGTH)),
    }
