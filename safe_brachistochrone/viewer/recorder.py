"""A Meshcat window that records the scene instead of sending it to a server.

:meth:`meshcat.Visualizer.static_html` asks a running Meshcat server for the
scene it holds and packs it, with the viewer's JavaScript inlined, into one
HTML page. :class:`SceneRecorder` is a window for :class:`meshcat.Visualizer`
that keeps that scene itself, exactly as the server does (one object, its
properties, its transform and its animation per path, a later command
replacing an earlier one), so that the same page is written without a server,
a port or a subprocess. Anything written with the Meshcat API, Pinocchio's
:class:`pinocchio.visualize.MeshcatVisualizer` included, is recorded.

:func:`static_page` writes the page. Unlike the server's, its commands are
decoded and applied in order as the page loads (not fetched
asynchronously), so that a script after them finds the scene built.
"""

from __future__ import annotations

import base64
import importlib.resources

#: The commands that change the scene, as the Meshcat server files them.
_KINDS = ("set_object", "set_property", "set_transform", "set_animation", "delete")


class _Node:
    __slots__ = ("animation", "children", "object", "properties", "transform")

    def __init__(self) -> None:
        self.object: bytes | None = None
        self.properties: list[bytes] = []
        self.transform: bytes | None = None
        self.animation: bytes | None = None
        self.children: dict[str, _Node] = {}

    def find(self, path: list[str]) -> _Node:
        node = self
        for name in path:
            node = node.children.setdefault(name, _Node())
        return node

    def walk(self):
        yield self
        for child in self.children.values():
            yield from child.walk()


class SceneRecorder:
    """A :class:`meshcat.Visualizer` window (``Visualizer(window=SceneRecorder())``).

    ``send`` files each command's msgpack bytes in a tree of paths, as the
    Meshcat server does; :meth:`commands` returns them in the order the
    server's static export replays them.
    """

    def __init__(self) -> None:
        self.tree = _Node()

    def send(self, command) -> None:
        data = command.lower()
        kind = data["type"]
        if kind not in _KINDS:
            return
        import umsgpack  # meshcat's own dependency: the optional extra ``viewer``

        path = [p for p in data["path"].split("/") if p]
        packed = umsgpack.packb(data)
        node = self.tree.find(path)
        if kind == "set_object":
            node.object, node.properties = packed, []
        elif kind == "set_property":
            node.properties.append(packed)
        elif kind == "set_transform":
            node.transform = packed
        elif kind == "set_animation":
            node.animation = packed
        elif path:
            self.tree.find(path[:-1]).children.pop(path[-1], None)
        else:
            self.tree = _Node()

    def commands(self) -> list[bytes]:
        """The recorded scene as Meshcat command messages (msgpack), in replay order.

        Objects, properties and transforms path by path, as the server's
        export, but the animations last: the viewer binds an animated
        property to the object found at load time, and an object set after
        the animation would replace the one it is bound to.
        """
        out: list[bytes] = []
        animations: list[bytes] = []
        for node in self.tree.walk():
            out += [node.object] if node.object is not None else []
            out += node.properties
            out += [node.transform] if node.transform is not None else []
            animations += [node.animation] if node.animation is not None else []
        return out + animations

    def close(self) -> None:
        """Nothing to close: no server was started."""


def viewer_javascript() -> str:
    """Meshcat's viewer (``main.min.js`` of the installed ``meshcat`` package), as text."""
    root = importlib.resources.files("meshcat") / "viewer" / "dist" / "main.min.js"
    return root.read_text(encoding="utf-8")


def static_page(commands: list[bytes], title: str, overlay: str = "", script: str = "") -> str:
    """One self-contained HTML page: Meshcat's viewer, the scene's commands, then ``script``.

    ``overlay`` is HTML placed over the scene; ``script`` JavaScript run once
    the scene is built (the viewer is the global ``viewer``). Nothing is
    loaded from elsewhere: the page opens offline from a file.
    """
    encoded = ",\n".join(f'"{base64.b64encode(c).decode("ascii")}"' for c in commands)
    js = viewer_javascript().replace("</script>", "<\\/script>")
    return f"""<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{title}</title>
<style>
body {{ margin: 0; font-family: sans-serif; }}
#meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
</style></head>
<body>
<div id="meshcat-pane"></div>
{overlay}
<script>
{js}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
var SCENE = [
{encoded}
];
for (const text of SCENE) {{
  viewer.handle_command_bytearray(Uint8Array.from(atob(text), c => c.charCodeAt(0)));
}}
{script}
</script>
</body>
</html>
"""
