"""The hair material -> preview look mapping (render/hair_material.py), pure numpy: the
Cycles formulas it follows, the orders a melanin series must keep, and finite values in the
panel's ranges for any input, extreme and broken ones included."""
import itertools
import math

import numpy as np
import pytest

from hair_preview.addon.render.hair_material import (EUMELANIN, HAIR_FIELDS, PHEOMELANIN, HairMaterial,
                                                     absorption, absorption_from_colour, albedo_scale,
                                                     exponents, lobe_width, preview_look)
from hair_preview.addon.render.object_look import ObjectLook
from hair_preview.addon.strands import HairError

pytestmark = pytest.mark.blender_free   # no Blender in reach: the bpy 4.2 leg leaves it out (Makefile)

LUMA = np.array([0.2126, 0.7152, 0.0722])   # Rec. 709 linear luminance


def melanin(m, redness=0.0, **kw) -> dict:
    return preview_look(HairMaterial(parametrization="MELANIN", melanin=m, melanin_redness=redness, **kw))


def test_melanin_absorption_is_cycles_own():
    """sigma_a = q ((1 - r) eumelanin + r pheomelanin), q = -ln(max(1 - m, 1e-4)), tint white
    adding nothing: Cycles' svm closure for the Melanin parametrization."""
    sigma = absorption(HairMaterial(parametrization="MELANIN", melanin=0.5, melanin_redness=0.25),
                       np.full(4, 0.3))
    assert np.allclose(sigma, math.log(2.0) * (0.75 * EUMELANIN + 0.25 * PHEOMELANIN), rtol=1e-12)
    full = absorption(HairMaterial(parametrization="MELANIN", melanin=1.0, melanin_redness=0.0), np.full(1, 0.3))
    assert np.allclose(full, -math.log(1e-4) * EUMELANIN), "melanin 1 stops at Cycles' 1e-4 floor"
    tinted = absorption(HairMaterial(parametrization="MELANIN", melanin=0.0, tint=(0.5, 0.25, 1.0)), np.full(1, 0.3))
    assert np.allclose(tinted, absorption_from_colour((0.5, 0.25, 1.0), np.full(1, 0.3)))
    assert tinted[0, 2] == 0.0 and tinted[0, 1] > tinted[0, 0] > 0.0


def test_direct_coloring_comes_back_as_its_colour():
    """Chiang 2016's inversion run forwards: exp(-sqrt(sigma_a) f(beta_n)) is the colour the
    absorption was made from, for any radial roughness; so Direct Coloring previews its colour."""
    rng = np.random.default_rng(5)
    for rgb, beta in zip(rng.uniform(1e-3, 1.0, (20, 3)), rng.uniform(0.0, 1.0, 20)):
        sigma = absorption_from_colour(rgb, np.array([beta]))
        assert np.allclose(np.exp(-np.sqrt(sigma[0]) * albedo_scale(beta)), rgb, rtol=1e-9)
        look = preview_look(HairMaterial(parametrization="COLOR", color=rgb, radial_roughness=beta,
                                         random_roughness=0.7))
        assert np.allclose(look["base_color"], rgb, rtol=1e-9)
    assert albedo_scale(0.0) == pytest.approx(5.969) and albedo_scale(1.0) == pytest.approx(3.375)


@pytest.mark.parametrize("redness", [0.0, 0.5, 1.0])
def test_more_melanin_is_darker(redness):
    amounts = np.linspace(0.0, 1.0, 21)
    lum = np.array([np.dot(melanin(m, redness)["base_color"], LUMA) for m in amounts])
    assert lum[0] == pytest.approx(1.0), "no pigment, white tint: white hair"
    assert np.all(np.diff(lum) < 0.0), lum
    assert lum[-1] < 1e-3


@pytest.mark.parametrize("amount", [0.25, 0.5, 0.75])
def test_redness_moves_the_hue_toward_red(amount):
    """Pheomelanin absorbs less red against green and blue than eumelanin does."""
    looks = [melanin(amount, r)["base_color"] for r in np.linspace(0.0, 1.0, 11)]
    red_green = [c[0] / c[1] for c in looks]
    red_blue = [c[0] / c[2] for c in looks]
    assert np.all(np.diff(red_green) > 0.0) and np.all(np.diff(red_blue) > 0.0)


def test_highlights_follow_roughness_coat_ior_and_offset():
    smooth, rough = melanin(0.5, roughness=0.1), melanin(0.5, roughness=0.6)
    assert smooth["primary_exponent"] > rough["primary_exponent"]
    assert smooth["secondary_exponent"] > rough["secondary_exponent"]
    assert smooth["primary_strength"] > rough["primary_strength"], "the same energy in a narrower lobe"
    default = melanin(0.5)
    assert default["primary_exponent"] == pytest.approx(4.0 * default["secondary_exponent"])
    coat = melanin(0.5, coat=0.5)
    assert coat["primary_exponent"] > default["primary_exponent"]
    assert coat["secondary_exponent"] == default["secondary_exponent"], "the coat narrows R alone"
    assert melanin(0.5, ior=2.0)["primary_strength"] > default["primary_strength"]
    assert melanin(0.5, ior=1.0)["primary_strength"] == 0.0, "no index step, no reflection"
    assert default["primary_shift"] == pytest.approx(math.tan(math.radians(4.0)))
    assert default["secondary_shift"] == pytest.approx(math.tan(math.radians(8.0)))
    flipped = melanin(0.5, offset=math.radians(-2.0))
    assert (flipped["primary_shift"], flipped["secondary_shift"]) == pytest.approx(
        (-default["primary_shift"], -default["secondary_shift"]))
    assert default["primary_tint"] == (1.0, 1.0, 1.0)
    assert max(default["secondary_tint"]) == pytest.approx(1.0)
    huang = preview_look(HairMaterial(model="HUANG", parametrization="MELANIN", melanin=0.5, roughness=0.2))
    assert huang["primary_exponent"] == pytest.approx(1.0 / 0.2 ** 2)
    assert preview_look(HairMaterial(model="HUANG", reflection=0.0))["primary_strength"] == 0.0
    assert preview_look(HairMaterial(model="HUANG", secondary_reflection=0.0))["secondary_strength"] == 0.0


def test_lobe_width_is_the_integral_of_the_preview_lobe():
    d = np.linspace(-math.pi / 2, math.pi / 2, 200001)
    for p in (0.0, 1.0, 3.0, 12.0, 120.0, 500.0):
        lobe = np.cos(d) ** p
        assert lobe_width(p) == pytest.approx(np.sum(0.5 * (lobe[1:] + lobe[:-1]) * np.diff(d)), rel=1e-6)
    assert exponents(HairMaterial(roughness=0.0)) == (500.0, 500.0), "clamped to the panel's range"


def test_a_plain_colour_passes_through_and_sets_nothing_else():
    assert preview_look(HairMaterial.plain((0.3, 0.2, 0.1))) == {"base_color": (0.3, 0.2, 0.1)}
    assert preview_look(HairMaterial.plain((2.0, -1.0, float("nan")))) == {"base_color": (1.0, 0.0, 0.0)}
    assert preview_look(HairMaterial.plain((0.3, 0.2, 0.1, 1.0)))["base_color"] == (0.3, 0.2, 0.1), "RGBA"


EXTREMES = {
    "melanin": (0.0, 1.0, -3.0, 7.0, float("nan"), float("inf")),
    "melanin_redness": (0.0, 1.0, -1.0, float("nan")),
    "roughness": (0.0, 1.0, -2.0, 1e9, float("nan")),
    "radial_roughness": (0.0, 1.0, 40.0),
    "coat": (0.0, 1.0, -1.0, 9.0),
    "ior": (0.0, 1.0, 1.55, 1e6, float("nan")),
    "offset": (0.0, -20.0, 20.0, float("inf")),
    "random_color": (0.0, 1.0, 5.0),
    "random_roughness": (0.0, 1.0, -4.0),
}
COLOURS = ((0.0, 0.0, 0.0), (1.0, 1.0, 1.0), (9.0, 1e-9, 0.5), (float("nan"), -1.0, float("inf")))
ABSORPTIONS = ((0.0, 0.0, 0.0), (-5.0, 1e30, 2.0), (float("nan"), 0.1, float("inf")))


def _extreme_materials(count: int = 1500):
    """A fixed sample of every parametrization and model crossed with extreme inputs."""
    rng = np.random.default_rng(11)
    for i in range(count):
        knobs = {name: values[rng.integers(len(values))] for name, values in EXTREMES.items()}
        yield HairMaterial(model=("CHIANG", "HUANG")[i % 2], parametrization=("ABSORPTION", "MELANIN", "COLOR")[i % 3],
                           color=COLOURS[rng.integers(len(COLOURS))], tint=COLOURS[rng.integers(len(COLOURS))],
                           absorption=ABSORPTIONS[rng.integers(len(ABSORPTIONS))],
                           reflection=float(rng.choice([-1.0, 0.0, 1.0, 3.0])), **knobs)


def test_no_input_gives_a_non_finite_or_out_of_range_look():
    corners = [HairMaterial(parametrization="MELANIN", melanin=m, roughness=r)
               for m, r in itertools.product((0.0, 1.0), (0.0, 1.0))]
    for material in itertools.chain(corners, _extreme_materials()):
        look = preview_look(material)
        assert set(look) == set(HAIR_FIELDS)
        values = np.array([v for f in HAIR_FIELDS for v in np.atleast_1d(look[f])], dtype=np.float64)
        assert np.isfinite(values).all(), (material, look)
        for name in ("base_color", "primary_tint", "secondary_tint"):
            assert all(0.0 <= c <= 1.0 for c in look[name]), (name, material)
        assert all(0.0 <= look[f"{lobe}_exponent"] <= 500.0 and 0.0 <= look[f"{lobe}_strength"] <= 2.0
                   and abs(look[f"{lobe}_shift"]) <= 0.5 + 1e-12 for lobe in ("primary", "secondary"))
        ObjectLook(**look)


def test_bad_kinds_and_values_are_named():
    with pytest.raises(HairError, match=r"hair material 'Fur': parametrization must be one of ABSORPTION"):
        HairMaterial(parametrization="PIGMENT", name="Fur")
    with pytest.raises(HairError, match=r"hair material 'Fur': model must be one of CHIANG, HUANG, PLAIN"):
        HairMaterial(model="MARSCHNER", name="Fur")
    with pytest.raises(HairError, match=r"hair material 'Fur': melanin must be a number, got 'dark'"):
        HairMaterial(melanin="dark", name="Fur")
    with pytest.raises(HairError, match=r"hair material 'Fur': tint must be three numbers"):
        HairMaterial(tint=(1.0, 0.5), name="Fur")
