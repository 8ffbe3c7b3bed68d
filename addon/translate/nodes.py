"""Reading Blender node trees for the translators: links, shader inputs and the warnings about them.

A material's or world's shader is the node linked to an input of its active output node (Cycles'
output when there is one), followed through reroutes and unmuted links (:func:`follow`). A supported
node's inputs are read unlinked (:class:`Inputs`): nodes linked into them (Fresnel, Layer Weight,
normal maps ...) are not evaluated, the inputs keep their unlinked default values, with one warning per
material and linked node listing the inputs it feeds (:class:`Notes`), except where a translator
evaluates the link (:meth:`Inputs.evaluated`: an Image Texture into a base colour, :mod:`.textures`). A NaN or infinite
input (a colour channel, a strength) reads as 0 and a negative emission strength emits nothing (as in
Cycles), each warned. On a Volume object, a geometry Attribute node's Fac linked into a density or
strength input reads the object's grid instead (:mod:`.vdb`). :func:`mix` and :func:`add` combine the
closures of Mix Shader and Add Shader for surfaces and volumes alike.
"""

import bpy
import numpy as np

DEFAULT_GREY = 0.8
"""Reflectance of objects without a material and of unsupported shader nodes (Blender's default grey)."""


WHITE = (1.0, 1.0, 1.0)


def etendue_settings(idblock):
    """``idblock.etendue`` read from the original datablock (evaluated copies of a reused VIEWPORT
    depsgraph are not refreshed when only Étendue's properties change); None if not registered."""
    original = getattr(idblock, "original", None) or idblock
    return getattr(original, "etendue", None)


def linked_output(socket):
    """The output socket feeding ``socket`` (through reroutes and unmuted links), or None."""
    seen = 0
    while socket is not None and socket.is_linked and seen < 64:
        links = [link for link in socket.links if not getattr(link, "is_muted", False)]
        if not links:
            return None
        if links[0].from_node.bl_idname != "NodeReroute":
            return links[0].from_socket
        node = links[0].from_node
        socket = node.inputs[0] if node.inputs else None
        seen += 1
    return None


def follow(socket):
    """The node feeding ``socket`` (through reroutes and unmuted links), or None."""
    output = linked_output(socket)
    return None if output is None else output.node


def linked_to_output(idblock, kind, name):
    """The node linked to input ``name`` of the active ``kind`` output of a material / world using nodes."""
    if not nodes_in_use(idblock):
        return None
    output = _output_node(idblock.node_tree, kind)
    return follow(output.inputs[name]) if output is not None else None


def _output_node(tree, kind):
    getter = getattr(tree, "get_output_node", None)
    if getter is not None:
        node = getter("CYCLES")
        if node is not None:
            return node
    outputs = [n for n in tree.nodes if n.bl_idname == kind]
    active = [n for n in outputs if getattr(n, "is_active_output", False)]
    return (active or outputs or [None])[0]


def nodes_in_use(idblock):
    """Whether a material / world uses its node tree (always in Blender 5; ``use_nodes`` in 4.x)."""
    if idblock.node_tree is None:
        return False
    if bpy.app.version < (5, 0, 0):
        return bool(idblock.use_nodes)
    return True


def format_value(value):
    """A number or colour for a warning: 0.3, (0.8, 0.2, 0.1)."""
    if isinstance(value, tuple):
        return "(" + ", ".join(f"{v:.3g}" for v in value) + ")"
    return f"{value:.3g}"


def _socket_value(socket):
    """A socket's unlinked value: a float (booleans 0 / 1), or a colour's (r, g, b)."""
    value = socket.default_value
    return tuple(value)[:3] if hasattr(value, "__len__") else float(value)


class Notes:
    """The warnings about one material or world, prefixed with its name.

    Calling it warns at once. Nodes linked into the inputs of supported nodes (textures, Fresnel, normal
    maps ...) are collected by :meth:`feeds` and reported by :meth:`flush`: one warning per node, listing
    every input it feeds.
    """

    def __init__(self, owner, warn):
        self.owner, self.warn = owner, warn
        self.fed = {}

    def __call__(self, message):
        self.warn(f"{self.owner}: {message}")

    def feeds(self, source, target):
        self.fed.setdefault(self._node(source), {})[target] = None

    def evaluated(self, source, target):
        """``source``'s link into ``target`` is evaluated: not reported."""
        targets = self.fed.get(self._node(source), {})
        targets.pop(target, None)
        if not targets:
            self.fed.pop(self._node(source), None)

    @staticmethod
    def _node(source):
        return f"node '{source.name}' ({source.bl_idname})"

    def flush(self):
        for node, targets in self.fed.items():
            self(f"{node} is not supported: traced with the unlinked default value of {', '.join(targets)}")
        self.fed.clear()


class Inputs:
    """A supported node's unlinked input values; reports the nodes linked into its inputs to ``notes``.

    ``fields``: the :class:`~etendue.addon.translate.vdb.FileGrids` of a Volume object (None elsewhere). There, a
    geometry Attribute node's Fac linked into one of :data:`_FIELD_INPUTS` reads the grid of its name
    (:meth:`field`) instead of being reported.
    """

    def __init__(self, node, notes, fields=None):
        self.node, self.notes, self.fields = node, notes, fields
        self.grids = {}
        for socket in node.inputs:
            output = linked_output(socket) if socket.enabled and socket.type != "SHADER" else None
            grid_name = _attribute_read(output) if fields is not None and socket.name in _FIELD_INPUTS else None
            if grid_name is not None:
                self.grids[socket.name] = (grid_name, fields.grid(grid_name))
            elif output is not None:
                notes.feeds(output.node, f"input '{socket.name}' of '{node.name}'")

    def colour(self, name, default=(0.8, 0.8, 0.8)):
        """Input ``name``'s (r, g, b); a NaN or infinite channel is noted and read as 0."""
        return self._finite(name, default)

    def value(self, name, default=0.0):
        """Input ``name``'s value; NaN or infinite is noted and read as 0."""
        return self._finite(name, default)

    def strength(self, name, default=1.0):
        """An emission strength: negative is noted and emits nothing (Cycles emits nothing either)."""
        value = self.value(name, default)
        if value < 0:
            self.note(f"{name} {value:.4g} is negative: emits nothing")
            return 0.0
        return value

    def _finite(self, name, default):
        socket = self.node.inputs.get(name)
        if socket is None:
            return default
        value = _socket_value(socket)
        channels = np.atleast_1d(np.asarray(value, dtype=np.float64))
        if np.all(np.isfinite(channels)):
            return value
        self.note(f"input '{name}' is {format_value(value)}, not a finite number: read as 0 where not finite")
        finite = np.where(np.isfinite(channels), channels, 0.0)
        return tuple(float(v) for v in finite) if isinstance(value, tuple) else float(finite[0])

    def field(self, name, default=0.0):
        """(value, (grid name, VoxelGrid) or None) of input ``name``: 1 and the grid that drives it, 0 for
        a grid the volume lacks (as Cycles reads a missing attribute), else its unlinked value and None."""
        if name not in self.grids:
            return self.value(name, default), None
        grid_name, grid = self.grids[name]
        return (0.0, None) if grid is None else (1.0, (grid_name, grid))

    def attribute(self, name):
        """(grid name, VoxelGrid) of the grid the string input ``name`` (a Principled Volume attribute)
        names, or None (no such grid, or not a Volume object)."""
        socket = self.node.inputs.get(name)
        if self.fields is None or socket is None or not socket.default_value:
            return None
        grid = self.fields.grid(socket.default_value, quiet=True)
        return None if grid is None else (socket.default_value, grid)

    def note(self, message):
        self.notes(f"{self.node.bl_label} '{self.node.name}': {message}")

    def evaluated(self, name):
        """The node linked into input ``name`` is evaluated by the translator: its warning is dropped."""
        socket = self.node.inputs[name]  # by name or identifier (5.x's Mix Shader: "Factor", identifier "Fac")
        self.notes.evaluated(linked_output(socket).node, f"input '{socket.name}' of '{self.node.name}'")

    def ignored(self, *defaults):
        """One note listing the inputs of ``defaults`` ((name, default value) pairs) the tracer ignores
        that are not at their default value (inputs this Blender version lacks are skipped)."""
        changed = []
        for name, default in defaults:
            socket = self.node.inputs.get(name)
            if socket is not None and socket.enabled and not np.allclose(_socket_value(socket), default, atol=1e-6):
                changed.append(f"{socket.name} {format_value(_socket_value(socket))}")
        if changed:
            self.note(f"{', '.join(changed)} not traced (ignored)")


def mix(inputs, branch):
    """(1 - Fac) first + Fac second; ``branch(socket, inputs)`` converts a shader input."""
    fac = float(np.clip(inputs.value("Fac", 0.5), 0.0, 1.0))
    first, second = (branch(socket, inputs) for socket in inputs.node.inputs[1:3])
    return first.scaled(1.0 - fac) + second.scaled(fac)


def add(inputs, branch):
    first, second = (branch(socket, inputs) for socket in inputs.node.inputs[0:2])
    return first + second


_FIELD_INPUTS = {"Density", "Strength", "Emission Strength", "Blackbody Intensity"}
"""Volume shader inputs an Attribute node may drive with a Volume object's grid."""


def _attribute_read(output):
    """The name of the grid a geometry Attribute node's Fac ``output`` reads, else None."""
    node = None if output is None else output.node
    if node is None or node.bl_idname != "ShaderNodeAttribute" or output.identifier != "Fac":
        return None
    return node.attribute_name if node.attribute_type == "GEOMETRY" else None
