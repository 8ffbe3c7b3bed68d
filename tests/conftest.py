"""Fixtures shared by every test directory. Nothing here imports bpy until a test asks for it."""

import numpy as np
import pytest


def _read_exr(path):
    """Channels ({name: (ny, nx) float32 array}) of every part of an EXR file, read with Blender's
    bundled OpenImageIO (the reader the product's :func:`etendue.addon.exr.write_exr` is checked with)."""
    from etendue.addon.exr import _oiio

    oiio = _oiio()
    reader = oiio.ImageInput.open(str(path))
    if reader is None:
        raise OSError(f"cannot read {path}: {oiio.geterror()}")
    channels, part = {}, 0
    while reader.seek_subimage(part, 0):
        spec = reader.spec()
        pixels = np.asarray(reader.read_image(part, 0, 0, spec.nchannels, "float"))
        for k, name in enumerate(spec.channelnames):
            channels[name] = pixels[..., k]
        part += 1
    reader.close()
    return channels


@pytest.fixture
def read_exr():
    """The EXR reader of the tests (the product only writes EXRs): path -> {channel name: array}."""
    return _read_exr
