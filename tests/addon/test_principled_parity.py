"""Parity of the Principled BSDF with Cycles itself (bpy's own Cycles on the CPU).

The same tiny scene (:func:`cycles_parity.floor_and_sphere`: a 4 m plane, a flat-shaded sphere, an area
light, a camera looking down at 25 degrees) is rendered by Cycles (256 samples per pixel) and by
Étendue (128 samples per pixel), each with seeds 1 and 2, and compared per 8 x 8 region
(:mod:`cycles_parity`). Étendue's Principled is an exact mapping of Cycles' (up to its albedo tables,
computed here by quadrature where Cycles reads 16^3 and 32^2 tables, and the fit Cycles uses for a
dielectric's average Fresnel), so every region of every channel must agree within 4 combined standard
errors. Measured (bpy 5.3, a 48 x 24 sphere): the default material's regions within 2.2 sigma (ratios
0.988-1.013); with the old mapping (Lambert base, no specular layer) they were up to 11 % too bright.
The flat-shaded sphere: Étendue has no smooth shading normals.
"""

import bpy
import numpy as np
import pytest
from cycles_parity import add_camera, add_light, add_plane, compare, floor_and_sphere


def _default_material(settings):
    """Blender's default material (a Principled BSDF) with ``settings`` set on its inputs."""
    def make():
        material = bpy.data.materials.new("Default")
        if material.node_tree is None:  # bpy 4.5 creates materials without nodes
            material.use_nodes = True
        principled = next(n for n in material.node_tree.nodes if n.type == "BSDF_PRINCIPLED")
        for name, value in settings.items():
            principled.inputs[name].default_value = value
        return material
    return make


@pytest.mark.parametrize("settings", [
    {},  # Blender's default material: base 0.8, roughness 0.5, IOR 1.5, Specular IOR Level 0.5
    {"Metallic": 0.6, "Roughness": 0.35, "Base Color": (0.7, 0.7, 0.7, 1.0), "Specular Tint": (0.6, 0.6, 0.6, 1.0),
     "Coat Weight": 0.8, "Coat Roughness": 0.15, "Coat Tint": (0.85, 0.85, 0.85, 1.0), "IOR": 1.6},
], ids=["default", "coated grey metal"])
def test_principled_regions_agree_with_cycles(blank, settings, tmp_path):
    """Every region and channel within 4 sigma, for grey colours (constant spectra: Étendue's spectral
    arithmetic is then Cycles' RGB arithmetic; colours: test_coloured_tints_differ_as_products_of_spectra)."""
    compare(floor_and_sphere(_default_material(settings)), tmp_path).assert_agree()


def test_coloured_tints_differ_as_products_of_spectra(blank, tmp_path):
    """Colours: Cycles multiplies RGB triples where Étendue multiplies spectra (the add-on's RGB ->
    spectrum), and the RGB of a product of spectra is not the product of their RGBs (base (0.9, 0.5,
    0.2) times a coat tint (0.8, 0.9, 1.0): 1.030, 0.993, 1.027 times the RGB product). So a colour seen
    in a colour differs: interreflections of that base between sphere and plane up to 12 % in blue, and
    the non-linear energy compensation of a coloured metal alone 0.6 % in blue (measured, bpy 5.3). The
    documented size asserted here, the whole-image ratio per channel of a coloured metal under a
    coloured coat with a coloured Specular Tint (plane alone, one bounce): 1.022, 1.002, 1.052
    (+- 0.01), every region within 6 %."""
    material = _default_material({"Metallic": 0.6, "Roughness": 0.35, "Base Color": (0.9, 0.5, 0.2, 1.0),
                                  "Specular Tint": (1.0, 0.7, 0.5, 1.0), "Coat Weight": 0.8,
                                  "Coat Roughness": 0.15, "Coat Tint": (0.8, 0.9, 1.0, 1.0)})

    def build(scene):
        add_plane(material())
        add_light("AREA", (0.8, -0.6, 2.0), energy=200.0, size=1.0)
        add_camera()

    comparison = compare(build, tmp_path)
    assert np.all(np.abs(comparison.image_ratio - (1.022, 1.002, 1.052)) < 0.01), comparison.image_ratio
    assert np.all(np.abs(comparison.ratio - 1.0) < 0.06), comparison.report()
