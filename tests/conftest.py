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



def _starts_in_background(item):
    return hasattr(getattr(item, "module", None), "start_in_background")


def pytest_collection_modifyitems(session, config, items):
    """The packaging tests (tests/addon/test_package.py) last: their slow jobs, started in the background
    at collection (:func:`pytest_collection_finish`), then overlap every other test."""
    items[:] = [item for item in items if not _starts_in_background(item)] + \
        [item for item in items if _starts_in_background(item)]


def pytest_collection_finish(session):
    """Start the slow jobs of the packaging tests (build the zips, install one into a clean profile and
    render there: other processes, mostly on one core) in a background thread when they are collected."""
    if session.config.option.collectonly:
        return
    for module in {item.module for item in session.items if _starts_in_background(item)}:
        module.start_in_background(session.items, session.config._tmp_path_factory.mktemp("background"))
