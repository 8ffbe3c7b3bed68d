"""Image textures against closed forms: filtering and wrapping (Cycles' conventions, written out here),
the sRGB transfer function, the RGB -> spectrum table, and textured surfaces seen by a camera.

The rendered scenes are a flat Lambertian quad in z = 0 under a uniform background of radiance L_b and
nothing else: the radiance leaving a point of reflectance rho is rho L_b exactly (the quad sees only the
background over its hemisphere, and nothing sees the quad's reflection back), so a pinhole camera
pixel's expected radiance is L_b times the mean reflectance over its footprint. A camera looking
straight down at a quad parallel to its image plane maps image area to quad area by one constant scale,
so that mean is the area-weighted mean over the footprint.
"""

import numpy as np
import pytest
from etendue import engine as et
from etendue.engine.integrator import rounds
from etendue.engine.spectral.colour import rgb_to_spectrum, spectrum_to_linear_rec709
from etendue.engine.spectral.spectrum import Binning
from etendue.engine.textures.filtering import colours_at
from etendue.engine.textures.spectra import colour_spectra

BAND = et.Band(400.0, 700.0, 6)
L_B = 2.0


def _image(rows):
    """An image (height, width, 3) of grey values ``rows`` (bottom row first)."""
    values = np.asarray(rows, dtype=np.float64)
    return np.repeat(values[:, :, None], 3, axis=2)


def _grey(texture, u, v=0.5):
    return colours_at(texture, np.atleast_1d(u), np.full(np.size(u), v))[0]


def test_srgb_decode_is_the_iec_transfer_function():
    """sRGB texels are decoded after filtering: c / 12.92 below 0.04045, ((c + 0.055) / 1.055)^2.4 above
    (IEC 61966-2-1); a linear texture passes values through."""
    codes = np.array([0.0, 0.01, 0.04, 0.0405, 0.2, 0.5, 0.9, 1.0])
    expected = np.array([c / 12.92 if c < 0.04045 else ((c + 0.055) / 1.055) ** 2.4 for c in codes])
    srgb = et.ImageTexture(_image([codes]), interpolation="closest", colour_space="srgb")
    linear = et.ImageTexture(_image([codes]), interpolation="closest")
    u = (np.arange(codes.size) + 0.5) / codes.size
    np.testing.assert_allclose(_grey(srgb, u), expected, rtol=1e-6)  # texels are float32
    np.testing.assert_allclose(_grey(linear, u), codes, rtol=1e-7)
    # Decoded after filtering (Cycles' 8-bit sRGB images): halfway between 0.2 and 0.5 decodes 0.35.
    pair = et.ImageTexture(_image([[0.2, 0.5]]), colour_space="srgb")
    assert _grey(pair, 0.5)[0] == pytest.approx(((0.35 + 0.055) / 1.055) ** 2.4, rel=1e-6)


def test_closest_and_linear_at_texel_centres_and_boundaries():
    """Two texels a, b along u (width 2): texel centres at u = 1/4, 3/4, their boundary at 1/2.
    Closest: a for u < 1/2, b from 1/2 on. Linear (repeat): a at u = 1/4, (a + b) / 2 at the boundary,
    a + (b - a)(2u - 1/2) between the centres, and (a + b) / 2 again at u = 0 (the wrap neighbour)."""
    a, b = 0.2, 0.7
    closest = et.ImageTexture(_image([[a, b]]), interpolation="closest")
    linear = et.ImageTexture(_image([[a, b]]), interpolation="linear")
    u = np.array([0.1, 0.25, 0.499, 0.5, 0.6, 0.75])
    np.testing.assert_allclose(_grey(closest, u), [a, a, a, b, b, b], rtol=1e-7)
    expected = [a + (b - a) * (0.5 - 2 * 0.1), a, a + (b - a) * (2 * 0.499 - 0.5), 0.5 * (a + b),
                a + (b - a) * (2 * 0.6 - 0.5), b]
    np.testing.assert_allclose(_grey(linear, u), expected, rtol=1e-6)
    assert _grey(linear, 0.0)[0] == pytest.approx(0.5 * (a + b), rel=1e-6)
    # v selects rows the same way: a 1 x 2 column image, bottom row first.
    column = et.ImageTexture(_image([[a], [b]]), interpolation="closest")
    np.testing.assert_allclose(colours_at(column, [0.5, 0.5], [0.3, 0.8])[0], [a, b], rtol=1e-7)


@pytest.mark.parametrize("extension, expected", [
    ("repeat", [0.4, 0.1, 0.2, 0.19]),
    ("extend", [0.1, 0.4, 0.4, 0.1]),
    ("clip", [0.0, 0.0, 0.0, 0.07]),
    ("mirror", [0.1, 0.4, 0.3, 0.1]),
])
def test_extension_outside_the_unit_square(extension, expected):
    """Texels 0.1, 0.2, 0.3, 0.4 along u (width 4), closest at u = -0.1 (x = -0.4: index -1), 1.1 (index
    4), 1.3 (index 5): repeat wraps (3, 0, 1), extend clamps (0, 3, 3), mirror reflects with period 8
    (0, 3, 2), clip is black. Last: linear at u = 0.05 (x - 1/2 = -0.3: taps -1 and 0 with weights 0.3
    and 0.7): repeat 0.3 x 0.4 + 0.7 x 0.1, extend and mirror 0.1, clip 0.7 x 0.1 (the outside tap is
    black)."""
    closest = et.ImageTexture(_image([[0.1, 0.2, 0.3, 0.4]]), interpolation="closest", extension=extension)
    linear = et.ImageTexture(_image([[0.1, 0.2, 0.3, 0.4]]), interpolation="linear", extension=extension)
    got = np.concatenate([_grey(closest, [-0.1, 1.1, 1.3]), _grey(linear, 0.05)])
    np.testing.assert_allclose(got, expected, rtol=1e-6, atol=1e-12)


def test_an_unassociated_texture_divides_the_filtered_colour_by_the_filtered_alpha():
    """Two texels of premultiplied colours a0 c0, a1 c1 and alphas a0, a1 along u (width 2, centres at
    u = 1/4, 3/4): linear filtering at weight w = 2u - 1/2 between the centres reads ((1 - w) a0 c0 + w a1
    c1) / ((1 - w) a0 + w a1), the straight colour at each centre; closest reads c0 or c1; sRGB decodes
    the quotient; alphas of 0 read black. Without ``unassociate`` the premultiplied colour is read."""
    c, a = np.array([0.8, 0.25]), np.array([0.25, 0.8])
    rgba = np.array([[[*(a[0] * c[0],) * 3, a[0]], [*(a[1] * c[1],) * 3, a[1]]]])
    u = np.array([0.25, 0.4, 0.5, 0.6, 0.75])
    w = 2.0 * u - 0.5
    quotient = ((1 - w) * a[0] * c[0] + w * a[1] * c[1]) / ((1 - w) * a[0] + w * a[1])
    linear = et.ImageTexture(rgba, interpolation="linear", extension="extend", unassociate=True)
    np.testing.assert_allclose(_grey(linear, u), quotient, rtol=1e-6)
    srgb = et.ImageTexture(rgba, interpolation="linear", extension="extend", colour_space="srgb", unassociate=True)
    np.testing.assert_allclose(_grey(srgb, u), np.where(quotient < 0.04045, quotient / 12.92,
                                                        ((quotient + 0.055) / 1.055) ** 2.4), rtol=1e-6)
    closest = et.ImageTexture(rgba, interpolation="closest", unassociate=True)
    np.testing.assert_allclose(_grey(closest, [0.2, 0.7]), c, rtol=1e-6)
    premultiplied = et.ImageTexture(rgba, interpolation="closest")
    np.testing.assert_allclose(_grey(premultiplied, [0.2, 0.7]), a * c, rtol=1e-6)
    clear = et.ImageTexture(np.zeros((1, 2, 4)), unassociate=True)
    assert np.all(_grey(clear, u) == 0.0)
    with pytest.raises(ValueError, match="unassociate needs"):
        et.ImageTexture(_image([[0.5]]), unassociate=True)


def test_table_spectra_keep_the_colour():
    """The table's spectrum of any colour has that colour: RGB is linear in the spectrum, so the
    blend of node spectra has the blend of their colours, each a fit within 0.4 % of max(rgb)
    (engine.spectral.colour); colours whose normalised colour is a node, greys among them, get
    rgb_to_spectrum's bin averages exactly."""
    binning = Binning(et.Band(380.0, 780.0, 40))
    rng = np.random.default_rng(3)
    rgb = rng.random((3, 64))
    back = spectrum_to_linear_rec709(colour_spectra(binning, rgb).T, binning.band)
    assert np.abs(back - rgb.T).max() < 0.006 * rgb.max(axis=0).max()
    on_nodes = np.array([[0.3, 0.3, 0.3], [0.2, 0.4, 0.8], [0.25, 0.5, 1.0], [0.6, 0.15, 0.075]]).T
    exact = np.array([binning(rgb_to_spectrum(c)) for c in on_nodes.T]).T
    np.testing.assert_allclose(colour_spectra(binning, on_nodes), exact, rtol=1e-15, atol=0)
    np.testing.assert_array_equal(colour_spectra(binning, np.array([[0.0], [0.0], [0.0]])), 0.0)


# ----------------------------------------------------------------------------------------------------
# Rendered: a quad in z = 0 under a uniform background.

QUAD = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]])
QUAD_TRIANGLES = np.array([[0, 1, 2], [0, 2, 3]])


def _quad(uv=None):
    """The unit quad [0, 1]^2 in z = 0 (normal +z) with UV = (x, y) or the corner coordinates ``uv``."""
    corners = QUAD[QUAD_TRIANGLES][:, :, :2] if uv is None else uv
    return et.TriangleMesh(QUAD, QUAD_TRIANGLES, coordinates={"UVMap": corners})


def _camera(pixels=(1, 1), height=2.0, place=None):
    """A camera above the quad's centre looking down, its field of view exactly the quad (before
    ``place``, a transform applied to camera and quad alike)."""
    frame = et.translate(0.5, 0.5, height)
    return et.PinholeCamera(pixels, 2 * np.arctan(0.5 / height), transform=frame if place is None else place @ frame)


def _radiance(scene, camera, samples, seed=1):
    reading = et.observe(scene, camera, samples, band=BAND, seed=seed)
    return (np.asarray(reading.spectral_radiance_W_m2_sr_nm), np.asarray(reading.spectral_radiance_error_W_m2_sr_nm))


def _bins(rgb):
    return Binning(BAND)(rgb_to_spectrum(rgb))


LAMP = et.DistantLight(1.0, direction=(0.3, 0.2, -1.0))


def _lit_quad(material, hidden_texture):
    """Spectral radiance seen by a 2 x 2 camera (64 spp) of the quad of ``material`` lit by :data:`LAMP`
    under a background of 0.5, the scene also holding one triangle below the quad, never hit, of base
    colour texture ``hidden_texture``: scenes with and without textures on the quad then have the same
    tables and random streams (bit-for-bit comparisons)."""
    scene = et.Scene(background=0.5, lights=[LAMP])
    hidden = et.TriangleMesh(QUAD[:3] - [0.0, 0.0, 5.0], [[0, 1, 2]], coordinates={"UVMap": np.zeros((1, 3, 2))})
    scene.add(_quad(), material)
    scene.add(hidden, et.Material(bsdf=et.Lambertian(0.5), textures={"base_color": hidden_texture}))
    return _radiance(scene, _camera((2, 2)), 64)[0]


def test_a_constant_texture_equals_the_untextured_material_exactly():
    """A texture of one colour c (on a table node) renders bit for bit as a Lambertian of
    rgb_to_spectrum(c): both scenes
    also hold one textured triangle below the quad, never hit (camera rays end on the quad, reflected
    ones go up), so both have the same tables and random streams (the bounce rounds trace both). And the
    mean is rho L_b within its error (rho the bin averages of c's spectrum)."""
    colour = (0.25, 0.5, 1.0)  # a node, exact in float32 (texels are float32), largest channel 1 (other colours
    # of a node differ by rounding: the table scales bin averages, rgb_to_spectrum integrals)
    texels = np.tile(colour, (3, 2, 1))
    hidden = et.TriangleMesh(QUAD[:3] - [0.0, 0.0, 5.0], [[0, 1, 2]], coordinates={"UVMap": np.zeros((1, 3, 2))})
    readings = []
    for interpolation in ("closest", "linear", None):
        texture = et.ImageTexture(texels, interpolation=interpolation or "closest")
        scene = et.Scene(background=L_B)
        textures = {"base_color": texture} if interpolation else {}
        scene.add(_quad(), et.Material(bsdf=et.Lambertian(rgb_to_spectrum(colour)), textures=textures))
        scene.add(hidden, et.Material(bsdf=et.Lambertian(0.5), textures={"base_color": texture}))
        readings.append(_radiance(scene, _camera(), 400))
    np.testing.assert_array_equal(readings[0][0], readings[2][0])
    # Bilinear weights summing to 1 only to rounding: equal within it.
    np.testing.assert_allclose(readings[1][0], readings[2][0], rtol=1e-15)
    mean, error = readings[0]
    np.testing.assert_array_less(np.abs(mean.ravel() - L_B * _bins(colour)), 4 * error.ravel() + 1e-12)


def test_two_texels_on_a_quad_give_the_area_weighted_mean():
    """Texel 0 (colour c0) covers x < f of the quad, texel 1 (c1) the rest (closest; corner UVs put
    u = 1/2 at x = f on a quad split there): the pixel that sees the whole quad reads L_b (f rho0 +
    (1 - f) rho1), rho the bin averages of rgb_to_spectrum (both colours normalise to table nodes)."""
    f = 0.3
    c0, c1 = (0.75, 0.1875, 0.09375), (0.15625, 0.3125, 0.625)  # exact in float32
    vertices = np.array([[0, 0, 0], [f, 0, 0], [f, 1, 0], [0, 1, 0], [1, 0, 0], [1, 1, 0]], dtype=np.float64)
    triangles = np.array([[0, 1, 2], [0, 2, 3], [1, 4, 5], [1, 5, 2]])
    u = np.array([0.0, 0.5, 0.5, 0.0, 1.0, 1.0])
    uv = np.stack([u[triangles], vertices[triangles][:, :, 1]], axis=2)
    texture = et.ImageTexture(np.array([[c0, c1]]), interpolation="closest")
    scene = et.Scene(background=L_B)
    scene.add(et.TriangleMesh(vertices, triangles, coordinates={"UVMap": uv}),
              et.Material(bsdf=et.Lambertian(0.5), textures={"base_color": texture}))
    assert rounds.eligible(scene.compile(BAND))  # a textured Lambertian: the bounce rounds look it up
    mean, error = _radiance(scene, _camera(), 20000)
    expected = L_B * (f * _bins(c0) + (1 - f) * _bins(c1))
    z = (mean.ravel() - expected) / error.ravel()
    assert np.all(np.abs(z) < 4), z
    assert error.max() < 0.01 * expected.max()


@pytest.mark.parametrize("placed", [False, True])
def test_each_quadrant_shows_its_texel(placed):
    """A 2 x 2 image of four greys on the quad (UV = (x, y)); a 2 x 2 camera whose pixels each see one
    quadrant: pixel (row r from the top, column c) shows texel (x = c, y = 1 - r) times L_b. Placed:
    the quad is one of two instances of its mesh, rotated, stretched and moved (and the camera with
    it): texture coordinates follow the mesh, not the world."""
    greys = np.array([[0.1, 0.3], [0.5, 0.9]])  # rows from the bottom: (y = 0: 0.1, 0.3), (y = 1: 0.5, 0.9)
    texture = et.ImageTexture(_image(greys), interpolation="closest")
    material = et.Material(bsdf=et.Lambertian(0.5), textures={"base_color": texture})
    scene = et.Scene(background=L_B)
    place = None
    if placed:
        place = et.translate(3.0, -1.0, 0.5) @ et.rotate_z(0.7) @ et.scale(1.5)
        far = et.translate(0.0, 0.0, -50.0)
        scene.add_instances(_quad(), material, [far.matrix, place.matrix])
    else:
        scene.add(_quad(), material)
    mean, _ = _radiance(scene, _camera((2, 2), place=place), 200)
    image = mean[..., 0]
    expected = L_B * greys[::-1].astype(np.float32)  # camera rows from the top; texels are float32
    np.testing.assert_allclose(image, expected, rtol=1e-12)
    assert np.all(mean == mean[..., :1])  # greys are flat spectra


def test_textured_principled_base_colour():
    """A textured Principled BSDF (metallic 0) of a constant colour renders bit for bit as the same
    Principled of that base colour (the model with a per-vertex base colour is the model)."""
    colour = (1.0, 0.25, 0.125)  # a node, largest channel 1 (see the Lambertian test)
    texture = et.ImageTexture(np.tile(colour, (1, 1, 1)), interpolation="closest")
    readings = [_lit_quad(et.Material(bsdf=et.Principled(rgb_to_spectrum(colour)), textures=textures), texture)
                for textures in ({"base_color": texture}, {})]
    np.testing.assert_array_equal(readings[0], readings[1])


def test_bad_texture_settings_are_refused_with_their_names():
    texture = et.ImageTexture(_image([[0.5]]))
    with pytest.raises(ValueError, match="interpolation"):
        et.ImageTexture(_image([[0.5]]), interpolation="cubic")
    with pytest.raises(ValueError, match="extension"):
        et.ImageTexture(_image([[0.5]]), extension="wrap")
    with pytest.raises(ValueError, match="texels"):
        et.ImageTexture(np.full((2, 2, 3), np.nan))
    with pytest.raises(ValueError, match="metallic 0"):
        et.Material(bsdf=et.Principled(metallic=0.5), textures={"base_color": texture})
    with pytest.raises(ValueError, match="not a textured input"):
        et.Material(bsdf=et.Lambertian(0.5), textures={"normal": texture})
    material = et.Material(bsdf=et.Lambertian(0.5), textures={"base_color": texture})
    scene = et.Scene(background=1.0)
    scene.add(et.Sphere(1.0), material, name="ball")
    with pytest.raises(ValueError, match="'ball'.*triangle mesh"):
        scene.compile(BAND)
    scene = et.Scene(background=1.0)
    scene.add(et.TriangleMesh(QUAD, QUAD_TRIANGLES), material, name="plain")
    with pytest.raises(ValueError, match="'plain'.*no corner coordinates 'UVMap'"):
        scene.compile(BAND)


def test_emission_colour_and_strength_textures():
    """A pure emitter (no BSDF) of radiance E times an emission colour texture c (unbounded: a colour of
    largest channel 2) and an emission strength texture (its luminance 0.2126 r + 0.7152 g + 0.0722 b):
    each camera quadrant sees E times c's spectrum (rgb_to_spectrum's bin averages: c normalises to a
    table node) times its strength texel's luminance; no noise (every path ends at its first hit)."""
    E = 1.5
    colours = np.array([[[2.0, 1.0, 0.5], [0.5, 0.5, 0.5]], [[0.25, 0.5, 1.0], [0.0, 0.0, 0.0]]])
    strengths = np.array([[[1.0, 1.0, 1.0], [0.5, 0.25, 1.0]], [[0.0, 2.0, 0.0], [3.0, 3.0, 3.0]]])
    material = et.Material(emission=E, textures={
        "emission_color": et.ImageTexture(colours, interpolation="closest"),
        "emission_strength": et.ImageTexture(strengths, interpolation="closest")})
    scene = et.Scene()
    scene.add(_quad(), material)
    mean, _ = _radiance(scene, _camera((2, 2)), 16)
    luminance = strengths @ np.array([0.2126, 0.7152, 0.0722])
    for row in range(2):
        for column in range(2):
            y, x = 1 - row, column  # camera rows from the top, image rows from the bottom
            expected = E * _bins(colours[y, x]) * luminance[y, x]
            np.testing.assert_allclose(mean[row, column], expected, rtol=1e-13, atol=1e-300)
    with pytest.raises(ValueError, match="emission texture needs an emission"):
        et.Material(bsdf=et.Lambertian(0.5), textures={"emission_color": et.ImageTexture(colours)})


def test_light_sampling_sees_a_textured_emitter():
    """A grey Lambertian floor (rho 0.5) lit only by a textured emitting quad above it: the floor's radiance
    seen by a camera is the same whether the emitter is reached by light sampling (a target) or by BSDF
    sampling only (not a target), both estimating the one integral (the texture enters through the hit
    lookup either way), and half the radiance of the same emitter untextured at the texture's mean
    luminance where the texture is half black, half white (closed form: the irradiance is linear in L,
    and the two halves are mirror images about the floor point below the centre)."""
    half = et.ImageTexture(_image([[0.0, 1.0]]), interpolation="closest")
    floor = et.TriangleMesh(np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], dtype=np.float64),
                            QUAD_TRIANGLES)
    lamp = et.TriangleMesh(QUAD - [0.5, 0.5, 0.0], QUAD_TRIANGLES[:, ::-1],
                           coordinates={"UVMap": QUAD[QUAD_TRIANGLES[:, ::-1]][:, :, :2]})
    camera = et.PinholeCamera((1, 1), 0.05, transform=et.translate(0.0, 0.0, 0.5))  # sees the floor's centre
    readings = []
    for target, textures, radiance in ((True, {"emission_color": half}, 2.0), (False, {"emission_color": half}, 2.0),
                                       (True, {}, 1.0)):
        scene = et.Scene()
        scene.add(floor, et.lambertian(0.5))
        scene.add(lamp, et.Material(emission=radiance, textures=textures), et.translate(0.0, 0.0, 1.0), target=target)
        readings.append(_radiance(scene, camera, 40000 if target else 160000, seed=5))
    (a, ea), (b, eb), (c, ec) = readings
    for (x, ex), (y, ey) in (((a, ea), (b, eb)), ((a, ea), (c, ec))):
        z = (x - y) / np.hypot(ex, ey)
        assert np.all(np.abs(z) < 4), z
    assert ea.max() < 0.01 * a.max()


def _transparent_mix(rho):
    """Cycles' Alpha as a Mix: Transparent(1) of weight 1 - t over a Lambertian(rho) of weight t."""
    return et.Mix([et.Transparent(1.0), et.Lambertian(rho)], [1.0, 0.0], slopes=[-1.0, 1.0])


def test_a_constant_mix_factor_texture_equals_the_mix_of_its_weights_exactly():
    """A mix factor texture of one value t renders bit for bit as the Mix of constant weights a + b t
    (the model with per-vertex weights is the model), both scenes holding one textured triangle below
    the quad, never hit (the same tables and random streams); a texel of 1.5 as one of 1 (t is clipped
    to [0, 1])."""
    components = [et.Lambertian(0.2), et.Principled(0.7, roughness=0.3)]
    readings = []
    for t, textured in ((0.25, True), (0.25, False), (1.5, True), (1.0, True)):  # exact in float32
        texture = et.ImageTexture(_image([[t]]), interpolation="closest")
        if textured:
            bsdf, textures = et.Mix(components, [1.0, 0.0], slopes=[-1.0, 1.0]), {"mix_factor": texture}
        else:
            bsdf, textures = et.Mix(components, [1.0 - t, t]), {}
        readings.append(_lit_quad(et.Material(bsdf=bsdf, textures=textures), texture))
    np.testing.assert_array_equal(readings[0], readings[1])
    np.testing.assert_array_equal(readings[2], readings[3])
    assert not np.array_equal(readings[0], readings[3])


def test_each_quadrant_mixes_by_its_factor_texel():
    """Alpha from an image: the quad's material is Transparent(1) with weight 1 - t over a Lambertian
    (rho) with weight t, t the mix factor texture's luminance clipped to [0, 1]. Under a uniform
    background L_b, a transparent crossing sees the background behind (L_b) and a Lambertian reflection
    rho L_b (module docstring), so camera pixel (row r from the top, column c) reads L_b (1 - t + t rho)
    for its quadrant's texel: 0 (all transparent), 2 (clipped to 1: all Lambertian), 0.3, and a colour of
    luminance 0.2126 r + 0.7152 g + 0.0722 b."""
    rho = 0.4
    texels = np.array([[[0.0, 0.0, 0.0], [2.0, 2.0, 2.0]], [[0.3, 0.3, 0.3], [0.5, 0.25, 1.0]]])
    t = np.clip(texels @ np.array([0.2126, 0.7152, 0.0722]), 0.0, 1.0)
    material = et.Material(bsdf=_transparent_mix(rho),
                           textures={"mix_factor": et.ImageTexture(texels, interpolation="closest")})
    scene = et.Scene(background=L_B)
    scene.add(_quad(), material)
    mean, error = _radiance(scene, _camera((2, 2)), 4000)
    expected = L_B * (1.0 - t + t * rho)[::-1]  # camera rows from the top, image rows from the bottom
    z = (mean[..., 0] - expected) / np.maximum(error[..., 0], 1e-300)
    assert np.all(np.abs(z) < 4), z
    assert np.all(error[..., 0] < 0.01 * expected)
    # Wholly transparent or wholly Lambertian quadrants: one component of weight 1, no noise.
    np.testing.assert_allclose(mean[1, :, 0], [L_B, L_B * rho], rtol=1e-12)
    # Two Lambertians (0.2 and 0.8) by the same factor: L_b ((1 - t) 0.2 + t 0.8), a Mix that takes no
    # fast path (its weights vary), without noise (every path ends on the background).
    scene = et.Scene(background=L_B)
    two = et.Mix([et.Lambertian(0.2), et.Lambertian(0.8)], [1.0, 0.0], slopes=[-1.0, 1.0])
    scene.add(_quad(), et.Material(bsdf=two, textures={"mix_factor": et.ImageTexture(texels, interpolation="closest")}))
    mean, _ = _radiance(scene, _camera((2, 2)), 16)
    t = np.clip(texels.astype(np.float32).astype(np.float64) @ np.array([0.2126, 0.7152, 0.0722]), 0.0, 1.0)
    np.testing.assert_allclose(mean[..., 0], L_B * ((1.0 - t) * 0.2 + t * 0.8)[::-1], rtol=1e-12)


def test_mix_factor_settings_are_checked():
    texture = et.ImageTexture(_image([[0.5]]))
    with pytest.raises(ValueError, match="mix_factor texture needs a Mix"):
        et.Material(bsdf=et.Lambertian(0.5), textures={"mix_factor": texture})
    with pytest.raises(ValueError, match="mix_factor texture needs a Mix"):
        et.Material(bsdf=et.Mix([et.Lambertian(0.5), et.Transparent(1.0)], [0.5, 0.5]),
                    textures={"mix_factor": texture})
    with pytest.raises(ValueError, match="at t = 0 and at t = 1"):
        et.Mix([et.Lambertian(0.5), et.Transparent(1.0)], [0.5, 0.5], slopes=[-1.0, 0.0])
    with pytest.raises(ValueError, match="one weight"):
        et.Mix([et.Lambertian(0.5)], [1.0], slopes=[0.0, 1.0])


def test_a_base_colour_texture_in_a_mix_colours_its_one_base_coloured_component():
    """Alpha and colour from images: Transparent(1) of weight 1 - t over a Lambertian of weight t, the
    Lambertian's reflectance a base colour texture's grey g: pixel (row r, column c) reads
    L_b (1 - t + t g) for its quadrant's texels. A single-component Mix of weight 0.75 whose Lambertian
    is textured: 0.75 g L_b (the weight kept: such a Mix takes no fast path). Both without noise where
    one component has all the weight, within 4 sigma elsewhere."""
    greys = np.array([[0.1, 0.3], [0.5, 0.9]])  # rows from the bottom
    factors = np.array([[0.0, 1.0], [0.5, 0.25]])
    colour = et.ImageTexture(_image(greys), interpolation="closest")
    factor = et.ImageTexture(_image(factors), interpolation="closest")
    g = greys.astype(np.float32).astype(np.float64)  # texels are float32
    expected = {"alpha": L_B * (1.0 - factors + factors * g)[::-1], "weight": L_B * 0.75 * g[::-1]}
    for name, material in (("alpha", et.Material(bsdf=_transparent_mix(0.5), textures={"base_color": colour,
                                                                                     "mix_factor": factor})),
                           ("weight", et.Material(bsdf=et.Mix([et.Lambertian(0.5)], [0.75]),
                                                  textures={"base_color": colour}))):
        scene = et.Scene(background=L_B)
        scene.add(_quad(), material)
        mean, error = _radiance(scene, _camera((2, 2)), 4000)
        deviation = np.abs(mean[..., 0] - expected[name])
        assert np.all(deviation < 4 * error[..., 0] + 1e-12 * expected[name]), (name, deviation, error[..., 0])
        noiseless = np.isin(factors[::-1], (0.0, 1.0)) if name == "alpha" else np.ones((2, 2), dtype=bool)
        np.testing.assert_allclose(mean[..., 0][noiseless], expected[name][noiseless], rtol=1e-12)


def test_a_textured_principled_in_a_mix_equals_its_untextured_colour_exactly():
    """A Principled (metallic 0) of a constant base colour texture inside a textured Mix (a constant alpha
    texture of 0.5 over Transparent(1)) renders bit for bit as the same Mix of that Principled
    untextured: the per-vertex base colour follows the vertices the Mix gives its component."""
    colour = (1.0, 0.25, 0.125)  # a node, largest channel 1 (see the Lambertian test)
    half = et.ImageTexture(_image([[0.5]]), interpolation="closest")
    base = et.ImageTexture(np.tile(colour, (1, 1, 1)), interpolation="closest")
    bsdf = et.Mix([et.Transparent(1.0), et.Principled(rgb_to_spectrum(colour))], [1.0, 0.0], slopes=[-1.0, 1.0])
    readings = []
    for textures in ({"base_color": base, "mix_factor": half}, {"mix_factor": half}):
        readings.append(_lit_quad(et.Material(bsdf=bsdf, textures=textures), base))
    np.testing.assert_array_equal(readings[0], readings[1])
    with pytest.raises(ValueError, match="exactly one of them"):
        et.Material(bsdf=et.Mix([et.Lambertian(0.2), et.Principled()], [0.5, 0.5]), textures={"base_color": base})


def test_each_quadrant_takes_its_roughness_texel_exactly():
    """A 2 x 2 roughness texture (values on the levels j / 32, and 0.26, traced at the nearest level 0.25)
    on a Principled quad under a distant light: camera pixel (row r, column c) renders bit for bit as
    the same pixel of the quad untextured at its quadrant's roughness (each pixel's samples are the
    same streams; every scene holds one textured triangle, never hit, so all have the same tables)."""
    roughness = np.array([[0.0, 0.25], [0.75, 0.26]])  # rows from the bottom
    texture = et.ImageTexture(_image(roughness), interpolation="closest")

    def render(r, textures):
        return _lit_quad(et.Material(bsdf=et.Principled(0.6, roughness=r), textures=textures), texture)

    textured = render(0.5, {"roughness": texture})
    for row in range(2):
        for column in range(2):
            level = round(roughness[1 - row, column] * 32) / 32
            np.testing.assert_array_equal(textured[row, column], render(level, {})[row, column])
    assert not np.array_equal(textured[0, 0], textured[0, 1])
    with pytest.raises(ValueError, match="roughness texture needs a Principled"):
        et.Material(bsdf=et.Lambertian(0.5), textures={"roughness": texture})


def test_a_roughness_texture_in_a_textured_mix_with_a_base_colour():
    """Roughness, base colour and alpha textures together (a Principled BSDF in a Mix over Transparent(1)),
    all constant: bit for bit the untextured Mix of the Principled of that roughness and colour (the
    levels' models take the per-vertex base colour and follow the vertices the Mix gives them)."""
    colour = (1.0, 0.25, 0.125)
    half = et.ImageTexture(_image([[0.5]]), interpolation="closest")
    rough = et.ImageTexture(_image([[0.375]]), interpolation="closest")
    base = et.ImageTexture(np.tile(colour, (1, 1, 1)), interpolation="closest")
    readings = []
    for roughness, textures in ((0.9, {"base_color": base, "mix_factor": half, "roughness": rough}),
                                (0.375, {"mix_factor": half})):
        bsdf = et.Mix([et.Transparent(1.0), et.Principled(rgb_to_spectrum(colour), roughness=roughness)], [1.0, 0.0],
                      slopes=[-1.0, 1.0])
        readings.append(_lit_quad(et.Material(bsdf=bsdf, textures=textures), base))
    np.testing.assert_array_equal(readings[0], readings[1])


def test_roughness_levels_keep_their_own_base_colour_whatever_bound_them_first():
    """A Principled model's roughness levels are made once and shared by its copies; a copy with per-vertex
    base colours (a texture's) asking for a level first must not leave its colours in the shared level:
    the original's level then evaluates as the Principled bound at that roughness, exactly."""
    binning = Binning(BAND)
    model = et.Principled(0.6, roughness=0.5).bind(binning)
    rng = np.random.default_rng(3)
    wo, wi = rng.normal(size=(2, 3, 50))
    wo, wi = wo / np.linalg.norm(wo, axis=0), wi / np.linalg.norm(wi, axis=0)
    wo[2], wi[2] = np.abs(wo[2]), np.abs(wi[2])
    model.with_base_color(rng.random((BAND.bins, 50))).with_roughness(np.full(50, 0.25)).eval(wo, wi)
    level = model.with_roughness(np.full(50, 0.25))
    np.testing.assert_array_equal(level.eval(wo, wi), et.Principled(0.6, roughness=0.25).bind(binning).eval(wo, wi))
