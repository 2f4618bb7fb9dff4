"""poroframe plugin: oxygen-driven vascular tone (post-occlusive reactive hyperaemia).

Registers the phase ``vascular_tone`` (:mod:`poroframe_vascular_tone.tone`): a vasodilator signal
produced by the local O2 deficit, washed out with a time constant, that scales the vascular
permeability. Select it next to the ``oxygen`` and ``vascular`` phases with
``[phases.vascular_tone]`` (see README.md).
"""

from poroframe_vascular_tone.tone import poroframe_register_phases

__all__ = ["poroframe_register_phases"]
