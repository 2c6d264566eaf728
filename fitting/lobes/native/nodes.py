"""How a native lobe is a Blender node: the node type, the socket of each parameter and the
node property each option sets. Plain data (no bpy), read by the closure harness and by
whatever builds native materials."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

from .versions import OPTION


@dataclass(frozen=True)
class NodeSpec:
    #: The shader node's ``bl_idname``.
    node: str
    #: Lobe parameter -> input socket name. Colour and vector sockets take one lobe per channel.
    sockets: Mapping[str, str]
    #: Node property -> value set whatever the options.
    settings: Mapping[str, str] = field(default_factory=dict)
    #: Lobe option -> (node property, {option value: property value}).
    options: Mapping[str, tuple[str, Mapping[str, str]]] = field(default_factory=dict)
    #: Parameters that are one channel of a colour or vector socket (an RGB node is one lobe
    #: per channel, each with that channel's value); the others are the node's single values.
    colour: tuple[str, ...] = ()
    #: Form (``blender`` option value) -> parameters whose socket that release's node lacks
    #: (4.2's Principled BSDF has no Diffuse Roughness): the lobe's form computes as if they
    #: were at their defaults, and a node tree leaves them out.
    absent: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    #: Parameter -> the first release whose socket the lobe follows; before it the parameter
    #: stays at its default and the socket is left alone (the Metallic BSDF has no thin film
    #: before 5.0; the Principled's film of 4.2 to 4.5 is another formula, not written).
    since: Mapping[str, tuple[int, int]] = field(default_factory=dict)

    def absent_for(self, options: Mapping[str, str]) -> tuple[str, ...]:
        """The parameters the node of a lobe with ``options`` has no socket for."""
        return tuple(self.absent.get(options.get(OPTION, ""), ()))

    def sockets_for(self, options: Mapping[str, str]) -> dict[str, str]:
        """Parameter -> socket name for the node of a lobe with ``options`` (its release's)."""
        gone = self.absent_for(options)
        return {name: socket for name, socket in self.sockets.items() if name not in gone}

    def has_socket(self, param: str, version) -> bool:
        """Whether the lobe follows the socket of ``param`` in Blender ``version``."""
        return param in self.sockets and tuple(version[:2]) >= self.since.get(param, (0, 0))

    def properties(self, options: Mapping[str, str]) -> dict[str, str]:
        """Every node property to set for a lobe with ``options``."""
        out = dict(self.settings)
        for name, (prop, values) in self.options.items():
            if name in options:
                out[prop] = values[options[name]]
        return out
