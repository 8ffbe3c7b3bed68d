"""Scientific images written with OpenImageIO (bundled with Blender): float32 EXR, named channels.

Blender's own multilayer writer is not relied upon for scientific outputs (its layout differs between
versions); these files hold exactly the channels given, top row first.
"""

import numpy as np


def _oiio():
    import bpy

    bpy.utils.expose_bundled_modules()  # puts Blender's bundled OpenImageIO on sys.path
    import OpenImageIO

    return OpenImageIO


def write_exr(path, channels):
    """Write ``channels`` ({name: (ny, nx) array}) as one float32 EXR part at ``path``.

    Raises OSError with OpenImageIO's message, which can be empty (on a full disk it is): callers write
    through :class:`.outputs.OutputFolder`, which names the file and asks the operating system why.
    """
    oiio = _oiio()
    names = list(channels)
    data = np.stack([np.asarray(channels[n], dtype=np.float32) for n in names], axis=-1)
    ny, nx = data.shape[:2]
    spec = oiio.ImageSpec(nx, ny, len(names), "float")
    spec.channelnames = tuple(names)
    out = oiio.ImageOutput.create(str(path))
    if out is None or not out.open(str(path), spec):
        raise OSError(oiio.geterror())
    written = out.write_image(data)
    closed = out.close()  # OpenEXR writes its last blocks and the offset table here
    if not (written and closed):
        raise OSError(out.geterror() or oiio.geterror())

